"""How much loop delay and how many missed samples the PBSMC gains survive (ROS-free).

The lockstep loop (:mod:`dea_controller.loop.closed_loop`) holds each command from the sample it
answers; a wall-clock loop through DDS, and more so through a hardware driver and a device link,
applies it some time later and now and then misses a sample. This runs the same law on the
simulated plant (eq. 15, Table 1) with the command taking effect ``delay`` after its sample and
a share of samples left unanswered (the last command held, dt measured across the gap), through
:func:`dea_controller.loop.closed_loop.simulate`'s ``latency``, and prints e_m / e_rms (eq. 17)
for the gains the search found and for the defaults (and writes them to ``bench/results/``).

Usage: ``python bench/delay_robustness.py``.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from bench_results import Figure, write_results
from dea_controller.analysis.metrics import tracking_errors, whole_periods
from dea_controller.laws import PbsmcController, PbsmcGains
from dea_controller.laws.pbsmc import DEFAULT_PBSMC_GAINS
from dea_controller.loop.closed_loop import simulate
from dea_controller.loop.latency_profile import LatencySampler
from dea_controller.loop.reference import SineTrajectory
from dea_controller.loop.voltage_map import VoltageMap

AMPLITUDE, OFFSET = 1.0e-4, 1.5e-4  # m: the reference generator's defaults
SEARCHED = PbsmcGains(lambda_=0.002, force_bound=0.009, kp=65.0, ki=1.0e5, kd=0.7)
CASES = ((0.1e-3, 0.0), (1.0e-3, 0.0), (1.5e-3, 0.0), (2.5e-3, 0.2))  # (delay s, missed share)


def fixed_delay(delay: float, missed: float, seed: int) -> LatencySampler:
    """Every command ``delay`` s late; a share ``missed`` of the samples never answered."""
    rng = np.random.default_rng(seed)
    return lambda: None if rng.random() < missed else delay


def run(
    gains: PbsmcGains, frequency: float, delay: float, missed: float, seed: int = 0
) -> tuple[float, float]:
    """e_m, e_rms (%) over the whole periods after the first, 3 s or 3 periods."""
    vmap = VoltageMap()
    record = simulate(
        PbsmcController(gains, lower_bound=vmap.min_force),
        SineTrajectory(AMPLITUDE, OFFSET, frequency),
        max(3.0, 3.0 / frequency),
        voltage_map=vmap,
        latency=fixed_delay(delay, missed, seed),
    )
    window = whole_periods(record.time, 1.0 / frequency)
    e = tracking_errors(record.measurement[window], record.reference[window])
    return e.max_error_percent, e.rms_error_percent


def main() -> None:
    """Print the table, and write it."""
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    header = " | ".join(f"{d * 1e3:.1f} ms, {m:.0%} missed" for d, m in CASES)
    print(f"e_m / e_rms (%), 1 kHz; command delay and missed samples: {header}")
    figures = []
    for name, gains in (("searched", SEARCHED), ("default", DEFAULT_PBSMC_GAINS)):
        print(f"{name}: ki {gains.ki:g}, kd {gains.kd:g}")
        for frequency in (0.5, 1.0, 4.0):
            errors = [run(gains, frequency, d, m) for d, m in CASES]
            row = " | ".join("{:.2f} / {:.2f}".format(*e) for e in errors)
            print(f"  {frequency:g} Hz: {row}")
            for (delay, missed), (e_m, e_rms) in zip(CASES, errors, strict=True):
                case = f"{name} gains, {frequency:g} Hz, {delay * 1e3:.1f} ms, {missed:.0%} missed"
                figures += [Figure(f"{case}: e_m", e_m, "%"), Figure(f"{case}: e_rms", e_rms, "%")]
    write_results(
        "delay_robustness",
        figures,
        details={
            "searched": dataclasses.asdict(SEARCHED),
            "default": dataclasses.asdict(DEFAULT_PBSMC_GAINS),
            "cases": [{"delay": d, "missed": m} for d, m in CASES],
        },
        note="Simulated on the plant (eq. 15, Table 1): no timing figure, no machine floor.",
    )


if __name__ == "__main__":
    main()

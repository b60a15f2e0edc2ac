"""How much loop delay and how many missed samples the PBSMC gains survive (ROS-free).

The lockstep loop (:mod:`dea_controller.loop.closed_loop`) holds each command from the sample it
answers; a wall-clock loop through DDS, and more so through a hardware driver and a device link,
applies it some time later and now and then misses a sample. This runs the same law on the
simulated plant (eq. 15, Table 1) with the command taking effect ``delay`` after its sample and
a share of samples left unanswered (the last command held, dt measured across the gap), and
prints e_m / e_rms (eq. 17) for the gains the search found and for the defaults.

Usage: ``python bench/delay_robustness.py``.
"""

from __future__ import annotations

import numpy as np

from dea_controller.analysis.metrics import tracking_errors, whole_periods
from dea_controller.laws import PbsmcController, PbsmcGains
from dea_controller.laws.pbsmc import DEFAULT_PBSMC_GAINS
from dea_controller.loop.reference import SineTrajectory
from dea_controller.loop.voltage_map import VoltageMap
from dea_plant_sim.plant import DeaPlant

AMPLITUDE, OFFSET = 1.0e-4, 1.5e-4  # m: the reference generator's defaults
SAMPLE_PERIOD = 1e-3  # s
SUBSTEPS = 4  # plant steps per sample, so that a delay need not be a whole sample
SEARCHED = PbsmcGains(lambda_=0.002, force_bound=0.009, kp=65.0, ki=1.0e5, kd=0.7)
CASES = ((0.1e-3, 0.0), (1.0e-3, 0.0), (1.5e-3, 0.0), (2.5e-3, 0.2))  # (delay s, missed share)


def run(
    gains: PbsmcGains, frequency: float, delay: float, missed: float, seed: int = 0
) -> tuple[float, float]:
    """e_m, e_rms (%) over the whole periods after the first, 3 s or 3 periods."""
    rng = np.random.default_rng(seed)
    vmap = VoltageMap()
    controller = PbsmcController(gains, lower_bound=vmap.min_force)
    trajectory = SineTrajectory(AMPLITUDE, OFFSET, frequency)
    plant = DeaPlant()
    n = round(max(3.0, 3.0 / frequency) / SAMPLE_PERIOD)
    pending: list[tuple[float, float]] = []  # (time it takes effect, V)
    applied = 0.0
    last: float | None = None
    times, measured, wanted = np.zeros(n), np.zeros(n), np.zeros(n)
    for k in range(n):
        t = k * SAMPLE_PERIOD
        y, x_d = plant.measure(), trajectory.sample(t).position
        times[k], measured[k], wanted[k] = t, y, x_d
        if last is None or rng.random() >= missed:
            output = 0.0 if last is None else controller.step(x_d, y, t - last)
            last = t
            pending.append((t + delay, vmap.voltage(output)[0]))
        for j in range(SUBSTEPS):
            while pending and pending[0][0] <= t + j * SAMPLE_PERIOD / SUBSTEPS + 1e-12:
                applied = pending.pop(0)[1]
            plant.step(applied, SAMPLE_PERIOD / SUBSTEPS)
    window = whole_periods(times, 1.0 / frequency)
    e = tracking_errors(measured[window], wanted[window])
    return e.max_error_percent, e.rms_error_percent


def main() -> None:
    """Print the table."""
    header = " | ".join(f"{d * 1e3:.1f} ms, {m:.0%} missed" for d, m in CASES)
    print(f"e_m / e_rms (%), 1 kHz; command delay and missed samples: {header}")
    for name, gains in (("searched", SEARCHED), ("default", DEFAULT_PBSMC_GAINS)):
        print(f"{name}: ki {gains.ki:g}, kd {gains.kd:g}")
        for frequency in (0.5, 1.0, 4.0):
            row = " | ".join(
                "{:.2f} / {:.2f}".format(*run(gains, frequency, d, m)) for d, m in CASES
            )
            print(f"  {frequency:g} Hz: {row}")


if __name__ == "__main__":
    main()

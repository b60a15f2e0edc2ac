"""How the controllers' default gains were found: a global search on the simulated plant.

Both laws get the same optimiser (scipy's differential evolution, fixed seed), the same budget,
the same references (sines with the project's default amplitude and offset at the given
frequencies) and the same cost: the worst, over frequencies, of e_m and e_rms (eq. 17) each
divided by the paper's PBSMC figure at that frequency (Table 3), measured over whole periods
after the first, in the ROS-free closed loop (:mod:`dea_controller.closed_loop`), which is what
the lockstep nodes compute. Prints the best gains and their errors at every frequency.

Usage: ``python bench/tune_gains.py [pbsmc|pid] [--maxiter 12] [--popsize 6]``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import Bounds, OptimizeResult, differential_evolution

from dea_controller.closed_loop import simulate
from dea_controller.controllers import PbsmcController, PbsmcGains, PidController, PidGains
from dea_controller.controllers.base import Controller
from dea_controller.controllers.pid import OutputLimits
from dea_controller.metrics import TrackingErrors, tracking_errors, whole_periods
from dea_controller.reference import SineTrajectory
from dea_controller.voltage_map import VoltageMap

AMPLITUDE, OFFSET = 1.0e-4, 1.5e-4  # m: the reference generator's defaults
PAPER_PBSMC = {0.1: (3.55, 0.56), 0.5: (4.26, 0.86), 1.0: (4.81, 1.24), 4.0: (8.72, 3.88)}
VOLTAGE_MAP = VoltageMap()

# log10 bounds of the searched gains (SI units)
BOUNDS = {
    "pbsmc": {
        "lambda_": (-4.0, -1.0),
        "force_bound": (math.log10(0.2 * VOLTAGE_MAP.max_force), math.log10(VOLTAGE_MAP.max_force)),
        "kp": (0.0, 3.5),
        "ki": (2.0, 6.5),
        "kd": (-4.0, 0.0),
    },
    "pid": {"kp": (0.0, 3.5), "ki": (2.0, 6.5), "kd": (-4.0, 0.0)},
}


def make_controller(kind: str, gains: dict[str, float]) -> Controller:
    """A controller of ``kind`` with ``gains``; the PID's limits are the amplifier's."""
    if kind == "pbsmc":  # as the node builds it: the proxy knows the actuator cannot pull
        return PbsmcController(PbsmcGains(**gains), lower_bound=VOLTAGE_MAP.min_force)
    limits = OutputLimits(VOLTAGE_MAP.min_force, VOLTAGE_MAP.max_force)
    return PidController(PidGains(**gains), limits)


def errors_at(kind: str, gains: dict[str, float], frequency: float, periods: int) -> TrackingErrors:
    """e_m, e_rms over ``periods`` whole periods after the first, at ``frequency``."""
    record = simulate(
        make_controller(kind, gains),
        SineTrajectory(AMPLITUDE, OFFSET, frequency),
        (periods + 1) / frequency,
    )
    window = whole_periods(record.time, 1.0 / frequency, skip=1)
    return tracking_errors(record.measurement[window], record.reference[window])


def cost(kind: str, gains: dict[str, float], frequencies: tuple[float, ...]) -> float:
    """Worst ratio of our e_m / e_rms to the paper's PBSMC row; 1e3 if the loop fails."""
    worst = 0.0
    for f in frequencies:
        try:
            e = errors_at(kind, gains, f, periods=1)
        except (RuntimeError, ValueError):  # unstable: the plant left its model's domain
            return 1e3
        paper_m, paper_rms = PAPER_PBSMC[f]
        worst = max(worst, e.max_error_percent / paper_m, e.rms_error_percent / paper_rms)
    return worst if math.isfinite(worst) else 1e3


def main() -> int:
    """Search, then print the best gains and the errors at all four frequencies."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("kind", choices=sorted(BOUNDS))
    parser.add_argument("--maxiter", type=int, default=12)
    parser.add_argument("--popsize", type=int, default=6)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    names = list(BOUNDS[args.kind])
    bounds = Bounds(
        np.array([BOUNDS[args.kind][n][0] for n in names], dtype=np.float64),
        np.array([BOUNDS[args.kind][n][1] for n in names], dtype=np.float64),
    )
    tuning_frequencies = (0.5, 1.0, 4.0)  # 0.1 Hz is checked after: 10x slower to simulate
    started = time.monotonic()

    def objective(x: NDArray[np.float64]) -> float:
        return cost(args.kind, dict(zip(names, 10.0**x, strict=True)), tuning_frequencies)

    def progress(intermediate_result: OptimizeResult) -> None:
        gains = 10.0**intermediate_result.x
        print(
            f"  {time.monotonic() - started:6.0f} s  best cost {intermediate_result.fun:.3f}  "
            + ", ".join(f"{n}={v:.4g}" for n, v in zip(names, gains, strict=True)),
            flush=True,
        )

    result = differential_evolution(
        objective,
        bounds,
        maxiter=args.maxiter,
        popsize=args.popsize,
        seed=args.seed,
        polish=False,
        callback=progress,
    )
    best = dict(zip(names, 10.0**result.x, strict=True))
    print(f"{args.kind}: cost {result.fun:.3f} after {result.nfev} runs")
    print("gains: " + ", ".join(f"{n}={v:.6g}" for n, v in best.items()))
    for f, (paper_m, paper_rms) in PAPER_PBSMC.items():
        e = errors_at(args.kind, best, f, periods=2)
        print(
            f"  {f:4.1f} Hz: e_m {e.max_error_percent:6.2f} % (paper PBSMC {paper_m}), "
            f"e_rms {e.rms_error_percent:5.2f} % (paper {paper_rms})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""A bounded global search over the logarithms of positive parameters, on a time budget.

Model identification (:mod:`dea_plant_sim.identification`: the 14 parameters of eq. 15) and gain
tuning (``dea_controller.experiments.tuning``) both search parameters that span decades; both
use scipy's differential evolution (fixed seed, bounded, no polishing) over their base-10
logarithms, and stop after the generation that passes ``budget`` seconds, keeping the best so
far. ROS-free; numpy and scipy.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import Bounds, OptimizeResult, differential_evolution

Values = dict[str, float]
# after each generation: its number (from 1), the best cost so far, its values, seconds elapsed
Progress = Callable[[int, float, Values, float], None]


@dataclass(frozen=True)
class SearchResult:
    """The best values found and what finding them took."""

    values: Values
    cost: float
    evaluations: int
    generations: int
    seconds: float
    stopped_by_budget: bool


def log_space_search(
    cost: Callable[[Values], float],
    log_bounds: Mapping[str, tuple[float, float]],
    *,
    start: Mapping[str, float] | None = None,
    seed: int = 0,
    popsize: int = 8,
    maxiter: int = 60,
    budget: float = 600.0,
    tol: float = 0.01,
    init: Literal["latinhypercube", "sobol"] = "latinhypercube",
    progress: Progress | None = None,
) -> SearchResult:
    """Minimise ``cost`` over values whose log10 lies within ``log_bounds`` (by name).

    ``start`` (values, clipped into the bounds) seeds the population. ``budget`` is in seconds
    of wall clock; the search also ends after ``maxiter`` generations or on convergence
    (``tol``, scipy's relative tolerance).
    """
    names = list(log_bounds)
    low = np.array([log_bounds[n][0] for n in names])
    high = np.array([log_bounds[n][1] for n in names])
    if not (names and np.all(low < high)):
        msg = f"log_bounds must give each name a low below its high, got {dict(log_bounds)}"
        raise ValueError(msg)
    x0 = None if start is None else np.clip(np.log10([float(start[n]) for n in names]), low, high)

    def values_of(x: NDArray[np.float64]) -> Values:
        return dict(zip(names, (10.0 ** np.asarray(x)).tolist(), strict=True))

    began = time.monotonic()
    generations = 0
    stopped = False

    def callback(intermediate_result: OptimizeResult) -> None:
        nonlocal generations, stopped
        generations += 1
        elapsed = time.monotonic() - began
        if progress is not None:
            best = values_of(intermediate_result.x)
            progress(generations, float(intermediate_result.fun), best, elapsed)
        if elapsed > budget:
            stopped = True
            raise StopIteration  # scipy ends the search and returns the best so far

    def objective(x: NDArray[np.float64]) -> float:
        return cost(values_of(x))

    result = differential_evolution(
        objective,
        Bounds(low, high),
        seed=seed,
        popsize=popsize,
        maxiter=maxiter,
        tol=tol,
        polish=False,
        init=init,
        x0=x0,
        callback=callback,
    )
    return SearchResult(
        values=values_of(result.x),
        cost=float(result.fun),
        evaluations=int(result.nfev),
        generations=generations,
        seconds=time.monotonic() - began,
        stopped_by_budget=stopped,
    )

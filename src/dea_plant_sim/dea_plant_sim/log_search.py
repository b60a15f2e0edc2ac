"""A bounded global search over the logarithms of positive parameters, on a time budget.

Model identification (:mod:`dea_plant_sim.identification`: the 14 parameters of eq. 15) and gain
tuning (``dea_controller.experiments.tuning``) both search parameters that span decades; both
use scipy's differential evolution (fixed seed, bounded, no polishing) over their base-10
logarithms, and stop after the generation that passes ``budget`` seconds, keeping the best so
far. ROS-free; numpy and scipy.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Literal, TypedDict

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
    converged: bool  # scipy's criterion: the population's costs spread within tol of their mean


BatchCost = Callable[[list[Values]], Sequence[float] | NDArray[np.float64]]
"""Many candidates' costs in one call (a batched simulation), in their order."""


@dataclass(frozen=True)
class SearchSettings:
    """How a search runs: its seed, its population, and the limits that end it."""

    seed: int = 0
    popsize: int = 8  # candidates per searched parameter (scipy's popsize)
    maxiter: int = 60  # generations at most
    budget: float = 600.0  # s of wall clock at most
    tol: float = 0.01  # converged once the costs spread within tol of their mean (scipy's)


class SearchKeywords(TypedDict):
    """What a search's command line sets of it, as keywords (``tune``'s and ``identify``'s)."""

    search: SearchSettings
    workers: int
    scheduler: str | None


def add_search_arguments(parser: argparse.ArgumentParser, defaults: SearchSettings) -> None:
    """``--seed``, ``--popsize``, ``--maxiter`` and ``--budget``, with ``defaults``' values."""
    parser.add_argument("--budget", type=float, default=defaults.budget, help="s at most")
    parser.add_argument("--maxiter", type=int, default=defaults.maxiter, help="generations at most")
    parser.add_argument("--popsize", type=int, default=defaults.popsize)
    parser.add_argument("--seed", type=int, default=defaults.seed)


def search_keywords(args: argparse.Namespace, defaults: SearchSettings) -> SearchKeywords:
    """A search's arguments as parsed (:func:`add_search_arguments`), over ``defaults``.

    ``--tol`` too where the command line has it, and the cluster's
    (:func:`~dea_plant_sim.parallel.add_cluster_arguments`).
    """
    search = replace(
        defaults,
        seed=args.seed,
        popsize=args.popsize,
        maxiter=args.maxiter,
        budget=args.budget,
        tol=getattr(args, "tol", defaults.tol),
    )
    return {"search": search, "workers": args.workers, "scheduler": args.scheduler}


def log_space_search(
    cost: Callable[[Values], float] | None,
    log_bounds: Mapping[str, tuple[float, float]],
    *,
    batch_cost: BatchCost | None = None,
    start: Mapping[str, float] | None = None,
    search: SearchSettings = SearchSettings(),
    init: Literal["latinhypercube", "sobol"] = "latinhypercube",
    progress: Progress | None = None,
) -> SearchResult:
    """Minimise ``cost`` over values whose log10 lies within ``log_bounds`` (by name).

    ``start`` (values, clipped into the bounds) seeds the population. The search ends after the
    generation that passes ``search.budget`` s of wall clock, after ``search.maxiter``
    generations, or on convergence (``search.tol``, scipy's relative tolerance).

    With ``batch_cost`` instead of ``cost``, each generation's candidates are scored in one
    call (scipy's ``vectorized``, which updates the population once per generation: another
    search path than ``cost``'s, as deterministic for a seed).
    """
    if (cost is None) == (batch_cost is None):
        msg = "give exactly one of cost and batch_cost"
        raise ValueError(msg)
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
    scored = 0  # candidates scored in batches (scipy counts a vectorised call as one)
    generations = 0
    stopped = False

    def callback(intermediate_result: OptimizeResult) -> None:
        nonlocal generations, stopped
        generations += 1
        elapsed = time.monotonic() - began
        if progress is not None:
            best = values_of(intermediate_result.x)
            progress(generations, float(intermediate_result.fun), best, elapsed)
        if elapsed > search.budget:
            stopped = True
            raise StopIteration  # scipy ends the search and returns the best so far

    def objective(x: NDArray[np.float64]) -> float:
        assert cost is not None
        return cost(values_of(x))

    def batch_objective(x: NDArray[np.float64]) -> NDArray[np.float64]:
        assert batch_cost is not None
        # scipy passes the candidates as columns, (parameters, candidates)
        nonlocal scored
        candidates = [values_of(column) for column in np.atleast_2d(x.T)]
        scored += len(candidates)
        return np.asarray(batch_cost(candidates), dtype=np.float64)

    batched = batch_cost is not None
    result = differential_evolution(
        # the stubs type only the scalar form; vectorised, it returns one cost per column
        batch_objective if batched else objective,  # type: ignore[arg-type]
        Bounds(low, high),
        vectorized=batched,
        updating="deferred" if batched else "immediate",
        seed=search.seed,
        popsize=search.popsize,
        maxiter=search.maxiter,
        tol=search.tol,
        polish=False,
        init=init,
        x0=x0,
        callback=callback,
    )
    return SearchResult(
        values=values_of(result.x),
        cost=float(result.fun),
        evaluations=scored if batched else int(result.nfev),
        generations=generations,
        seconds=time.monotonic() - began,
        stopped_by_budget=stopped,
        converged=bool(result.success) and not stopped,
    )

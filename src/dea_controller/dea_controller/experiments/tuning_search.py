"""The gain search: scipy's differential evolution over the gains' logarithms, within ``BOUNDS``.

Both laws get the same optimiser, fixed seed, budget and cost (:func:`~.tuning_cost.cost`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from dea_controller.experiments.tuning_cases import VOLTAGE_MAP, Case, training_cases
from dea_controller.experiments.tuning_cost import candidate_costs, cost, draw_statistic
from dea_controller.loop.law_builders import BUILDERS
from dea_plant_sim.log_search import SearchSettings, log_space_search
from dea_plant_sim.parallel import ChunkedMap

# log10 bounds of the searched gains (SI units)
# each candidate simulates every training case: a small population, few generations
TUNING_SEARCH = SearchSettings(popsize=6, maxiter=12, budget=3600.0)
BOUNDS: dict[str, dict[str, tuple[float, float]]] = {
    "pbsmc": {
        "lambda_": (-4.0, -1.0),
        "force_bound": (
            math.log10(0.01 * VOLTAGE_MAP.max_force),
            math.log10(VOLTAGE_MAP.max_force),
        ),
        "kp": (0.0, 3.5),
        "ki": (2.0, 6.5),
        "kd": (-4.0, 0.0),
    },
    "pid": {"kp": (0.0, 3.5), "ki": (2.0, 6.5), "kd": (-4.0, 0.0)},
}


@dataclass(frozen=True)
class Tuning:
    """What the search found."""

    kind: str
    gains: dict[str, float]
    cost: float
    start_cost: float | None  # of the given starting gains
    evaluations: int
    seconds: float
    # scipy's criterion held (the population's costs within tol of their mean), not the budget
    # or maxiter that ended the search
    converged: bool = False


def tune(
    kind: str,
    cases: Sequence[Case] | None = None,
    *,
    start: Mapping[str, float] | None = None,
    search: SearchSettings = TUNING_SEARCH,
    progress: Callable[[float, float, dict[str, float]], None] | None = None,
    workers: int = 1,
    scheduler: str | None = None,
    statistic: str = "worst",
) -> Tuning:
    """Search the gains of ``kind`` (``pbsmc`` or ``pid``) minimising :func:`~.tuning_cost.cost`.

    On ``cases``, :func:`~.tuning_cases.training_cases` by default, each case scored by
    ``statistic`` over its draws (:func:`~.tuning_cost.draw_statistic`). Each generation's
    candidates are scored as one batch, split over ``workers`` local processes or the workers of the
    Dask cluster at ``scheduler`` (:class:`~dea_plant_sim.parallel.ChunkedMap`): the same gains for
    a seed wherever they run.
    """
    if kind not in BOUNDS:
        msg = f"kind must be one of {', '.join(BOUNDS)}, got {kind!r}"
        raise ValueError(msg)
    training = training_cases() if cases is None else list(cases)
    if not training:
        msg = "no cases to tune on"
        raise ValueError(msg)
    draw_statistic([0.0], statistic)  # refuses an unknown statistic before the search
    start_cost = None if start is None else cost(kind, dict(start), training, statistic)
    with ChunkedMap(
        candidate_costs, (kind, training, statistic), workers=workers, scheduler=scheduler
    ) as scores:
        found = log_space_search(
            None,
            BOUNDS[kind],
            batch_cost=scores,
            start=start,
            search=search,
            progress=None
            if progress is None
            else lambda _g, best, gains, t: progress(t, best, gains),
        )
    return Tuning(
        kind=kind,
        gains=found.values,
        cost=found.cost,
        start_cost=start_cost,
        evaluations=found.evaluations,
        seconds=found.seconds,
        converged=found.converged,
    )


def default_gains(kind: str) -> dict[str, float]:
    """The node's default gains of ``kind`` (its parameters' defaults)."""
    defaults = {spec.name: spec.default for spec in BUILDERS[kind].parameters}
    return {n: float(defaults[n]) for n in BOUNDS[kind]}

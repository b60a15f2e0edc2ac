"""Identifying the parameters of eq. (15) from open-loop records (ROS-free; numpy and scipy).

The paper fits the 14 parameters of its model to open-loop responses at 0.1, 1.0 and 4.0 Hz by
minimising the loss of eq. (16), a weighted sum of the mean squared error and the largest
error, with Bayesian optimisation. Here the optimiser is scipy's differential evolution (a
well-kept global optimiser; fixed seed, bounded search, a time budget), over the logarithms of
the parameters (they span six decades), and each record's errors are taken in % of its range,
so that the frequencies weigh alike:

    J = w1 * mean over every sample of every record of e^2 + w2 * max |e|,
    e = 100 (y_a - y_r) / (max y_a - min y_a)   [%]

A record is a run from rest: the voltage applied over each sample period (V) and the
displacement measured at each sample (m). The model is simulated from rest under the same
voltage (zero-order hold); after its first ``EXACT_START`` s a long record is simulated on a
coarser step (at least ``STEPS_PER_PERIOD`` steps per period of the record, each holding the
RMS of the voltages it spans, since the force goes as U^2), which keeps a loss evaluation near
0.1 s.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from dea_plant_sim.batch import BatchedDeaPlant, BatchParams
from dea_plant_sim.log_search import SearchSettings, log_space_search
from dea_plant_sim.model import DeaModelParams
from dea_plant_sim.parallel import ChunkedMap
from dea_plant_sim.plant import DeaPlant

FloatArray = NDArray[np.float64]
STEPS_PER_PERIOD = 200
EXACT_START = 0.2  # s simulated one sample per step at the start of a record
PARAMETERS = DeaModelParams.field_names()
# the fit's search: tol asks for all but identical losses (the generations end it)
IDENTIFY_SEARCH = SearchSettings(tol=1e-8)
_NO_LIMIT = 1e9  # V: the model is fitted to the voltages applied, whatever the amplifier's limit


@dataclass(frozen=True)
class OpenLoopRecord:
    """One open-loop run from rest, sampled every ``dt`` s."""

    voltage: FloatArray  # V, applied over each sample period (from that sample on)
    displacement: FloatArray  # m, measured at each sample (before its voltage applies)
    dt: float  # s
    frequency: float  # Hz, of the reference that produced it
    name: str = ""
    steps_per_period: int = STEPS_PER_PERIOD  # the coarsest simulation step allowed

    def __post_init__(self) -> None:
        """Refuse records that cannot be simulated."""
        if self.voltage.shape != self.displacement.shape or self.voltage.ndim != 1:
            msg = "voltage and displacement must be 1-D and of one length"
            raise ValueError(msg)
        if self.voltage.size < 2:
            msg = f"record {self.name!r} has fewer than two samples"
            raise ValueError(msg)
        if not (np.all(np.isfinite(self.voltage)) and np.all(np.isfinite(self.displacement))):
            msg = f"record {self.name!r} has non-finite samples"
            raise ValueError(msg)
        if not (self.dt > 0.0 and self.frequency > 0.0):
            msg = f"dt and frequency must be positive, got {self.dt}, {self.frequency}"
            raise ValueError(msg)

    @property
    def stride(self) -> int:
        """Samples per simulation step: at least ``steps_per_period`` steps per period."""
        return max(1, math.floor(1.0 / (self.frequency * self.steps_per_period * self.dt)))


@dataclass(frozen=True)
class _Schedule:
    """How :func:`predict` steps a record: the voltage held over each step and its length."""

    held: FloatArray  # V, the RMS of the record's voltages over each step
    lengths: list[int]  # samples per step
    edges: NDArray[np.int64]  # the sample index each step ends at, from 0


def _schedule(record: OpenLoopRecord) -> _Schedule:
    n, stride = record.voltage.size, record.stride
    exact = min(n, max(1, round(EXACT_START / record.dt)))
    lengths = [1] * exact
    rest = n - exact
    lengths += [stride] * (rest // stride) + ([rest % stride] if rest % stride else [])
    edges = np.concatenate(([0], np.cumsum(lengths)))
    squares = np.concatenate(([0.0], np.cumsum(record.voltage**2)))
    held = np.sqrt((squares[edges[1:]] - squares[edges[:-1]]) / np.diff(edges))
    return _Schedule(held, lengths, edges)


def predict(params: DeaModelParams, record: OpenLoopRecord) -> FloatArray:
    """The model's displacement (m) at the record's samples, from rest, under its voltage.

    The first ``EXACT_START`` s are simulated one sample per step (the run starts with a step
    of voltage that the fast branches follow within a millisecond), the rest on steps of
    ``stride`` samples, each holding the RMS of its voltages; between steps the displacement
    is interpolated linearly.
    """
    schedule = _schedule(record)
    after = np.empty(schedule.held.size)
    plant = DeaPlant(params, max_voltage=_NO_LIMIT)
    for i, (voltage, length) in enumerate(
        zip(schedule.held.tolist(), schedule.lengths, strict=True)
    ):
        plant.step(voltage, length * record.dt)
        after[i] = plant.position
    n = record.voltage.size
    return np.interp(np.arange(n), schedule.edges, np.concatenate(([0.0], after)))


def predict_batch(
    params: Sequence[DeaModelParams] | BatchParams, record: OpenLoopRecord
) -> FloatArray:
    """:func:`predict` for many parameter sets at once, shape (B, n) (m).

    Equal to it to rounding (:mod:`dea_plant_sim.batch`). A row is NaN from where its plant
    failed.
    """
    batch = params if isinstance(params, BatchParams) else BatchParams.from_model(params)
    (predicted,) = _predict_records(batch, [record])
    return predicted


def _predict_records(batch: BatchParams, records: Sequence[OpenLoopRecord]) -> list[FloatArray]:
    """:func:`predict_batch` of each record."""
    predicted = []
    for record in records:
        schedule = _schedule(record)
        after = _step_ends(batch, record, schedule)
        predicted.append(_interpolate(after, schedule.edges, record.voltage.size))
    return predicted


def _step_ends(batch: BatchParams, record: OpenLoopRecord, schedule: _Schedule) -> FloatArray:
    """The batch's positions (m) from rest through the record's schedule, (B, S + 1).

    Column k is the position at the schedule's edge k (column 0 the start, 0 m).

    One batched simulation per record, not one of them all: a record's coarse steps take the
    exponential several more squarings than 1 ms steps, and a batch mixing them squares every
    plant as often (measured: half the evaluations per second).
    """
    plant = BatchedDeaPlant(batch, max_voltage=_NO_LIMIT)
    after = plant.run(schedule.held, np.asarray(schedule.lengths) * record.dt)
    return np.hstack((np.zeros((plant.size, 1)), after))


def _interpolate(after: FloatArray, edges: NDArray[np.int64], samples: int) -> FloatArray:
    """np.interp of each row at the samples 0..samples-1 (the rows share the abscissae)."""
    at = np.arange(samples)
    index = np.clip(np.searchsorted(edges, at, side="right") - 1, 0, edges.size - 2)
    low, high = edges[index], edges[index + 1]
    weight = (at - low) / (high - low)
    return after[:, index] + weight * (after[:, index + 1] - after[:, index])


@numba.njit(cache=True)
def _add_record_errors(
    after: FloatArray,
    edges: NDArray[np.int64],
    measured: FloatArray,
    span: float,
    squares: FloatArray,
    compensation: FloatArray,
    largest: FloatArray,
) -> None:
    """Add one record to each plant's running terms of eq. (16) (compiled).

    The errors are ``e = 100 (measured - predicted) / span`` (%), predicted as
    :func:`_interpolate` does (the same arithmetic), without building the (B, n) arrays.
    ``squares`` + ``compensation`` is the sum of e^2 (Neumaier's compensated sum: its rounding
    does not grow with the record's length), ``largest`` the largest |e|. A non-finite error
    leaves the sum non-finite, which the caller scores inf.
    """
    for plant in range(after.shape[0]):
        total, carry, peak = squares[plant], compensation[plant], largest[plant]
        for k in range(edges.shape[0] - 1):
            low, high = edges[k], edges[k + 1]
            start = after[plant, k]
            rise = after[plant, k + 1] - start
            for sample in range(low, high):
                weight = (sample - low) / (high - low)
                error = 100.0 * (measured[sample] - (start + weight * rise)) / span
                square = error * error
                added = total + square
                if abs(total) >= square:
                    carry += (total - added) + square
                else:
                    carry += (square - added) + total
                total = added
                peak = max(peak, abs(error))
        squares[plant], compensation[plant], largest[plant] = total, carry, peak


def _span(measured: FloatArray) -> float:
    """The measured range (m); ValueError if it is 0 (the errors are in % of it)."""
    span = float(np.max(measured) - np.min(measured))
    if span <= 0.0:
        msg = "a record whose displacement never changes cannot be fitted"
        raise ValueError(msg)
    return span


def errors_percent(measured: FloatArray, predicted: FloatArray) -> FloatArray:
    """(measured - predicted) in % of the measured range."""
    return 100.0 * (measured - predicted) / _span(measured)


def loss(
    params: DeaModelParams, records: Sequence[OpenLoopRecord], w1: float = 1.0, w2: float = 1.0
) -> float:
    """Eq. (16) on the records, errors in % of each record's range (module docstring)."""
    errors = [errors_percent(r.displacement, predict(params, r)) for r in records]
    every = np.concatenate(errors)
    if not np.all(np.isfinite(every)):
        return math.inf
    return float(w1 * np.mean(every**2) + w2 * np.max(np.abs(every)))


def candidate_losses(
    candidates: Sequence[Mapping[str, float]],
    base: DeaModelParams,
    records: Sequence[OpenLoopRecord],
    w1: float,
    w2: float,
) -> FloatArray:
    """:func:`loss_batch` of ``base`` with each candidate's values put in (a search's batch)."""
    return loss_batch([dataclasses.replace(base, **c) for c in candidates], records, w1, w2)


def loss_batch(
    params: Sequence[DeaModelParams],
    records: Sequence[OpenLoopRecord],
    w1: float = 1.0,
    w2: float = 1.0,
) -> FloatArray:
    """:func:`loss` of each parameter set, shape (B,), in one batched simulation.

    inf for a set whose plant failed (pull-in) on any record.
    """
    batch = BatchParams.from_model(params)
    squares, compensation, largest = (np.zeros(batch.size) for _ in range(3))
    for record in records:
        schedule = _schedule(record)
        _add_record_errors(
            _step_ends(batch, record, schedule),
            schedule.edges,
            np.ascontiguousarray(record.displacement, dtype=np.float64),
            _span(record.displacement),
            squares,
            compensation,
            largest,
        )
    samples = sum(record.voltage.size for record in records)
    with np.errstate(over="ignore", invalid="ignore"):  # a candidate that ran away: inf
        costs = w1 * ((squares + compensation) / samples) + w2 * largest
    return np.where(np.isfinite(costs), costs, math.inf)


@dataclass(frozen=True)
class Fit:
    """What the search found."""

    params: DeaModelParams
    loss: float
    evaluations: int
    generations: int
    seconds: float
    stopped_by_budget: bool
    converged: bool  # the search's own criterion (``tol``) ended it, not a limit


def identify(
    records: Sequence[OpenLoopRecord],
    *,
    start: DeaModelParams | None = None,
    free: Sequence[str] = PARAMETERS,
    bounds_factor: float = 10.0,
    w1: float = 1.0,
    w2: float = 1.0,
    search: SearchSettings = IDENTIFY_SEARCH,
    progress: Callable[[int, float, float], None] | None = None,
    workers: int = 1,
    scheduler: str | None = None,
) -> Fit:
    """Fit the ``free`` parameters of eq. (15) to ``records`` by differential evolution.

    Each free parameter is searched in [start / bounds_factor, start * bounds_factor] on a log
    scale (``start``: Table 1 unless given); the others keep ``start``'s values. The search
    stops after ``search.maxiter`` generations, once ``search.budget`` s have passed, or once it
    has converged: the population's losses spread by at most ``search.tol`` times their mean
    (scipy's criterion; the default asks for all but identical losses); ``progress`` is called after
    each generation with (generation, best loss, seconds so far).

    Each generation is scored as one batch (:func:`loss_batch`), split over ``workers`` local
    processes or the workers of the Dask cluster at ``scheduler``
    (:class:`~dea_plant_sim.parallel.ChunkedMap`): the same fit for a seed wherever it runs.
    """
    if not records:
        msg = "no record to fit"
        raise ValueError(msg)
    unknown = sorted(set(free) - set(PARAMETERS))
    if unknown or not free:
        msg = f"free must name parameters of eq. (15) ({', '.join(PARAMETERS)}), got {unknown}"
        raise ValueError(msg)
    if not bounds_factor > 1.0:
        msg = f"bounds_factor must be above 1, got {bounds_factor}"
        raise ValueError(msg)
    base = start or DeaModelParams()
    half = math.log10(bounds_factor)
    centre = np.log10([getattr(base, name) for name in free])
    log_bounds = {
        name: (float(c - half), float(c + half)) for name, c in zip(free, centre, strict=True)
    }

    with ChunkedMap(
        candidate_losses, (base, records, w1, w2), workers=workers, scheduler=scheduler
    ) as scores:
        found = log_space_search(
            None,
            log_bounds,
            batch_cost=scores,
            search=search,
            init="sobol",
            progress=None if progress is None else lambda g, best, _v, t: progress(g, best, t),
        )
    return Fit(
        params=dataclasses.replace(base, **found.values),
        loss=found.cost,
        evaluations=found.evaluations,
        generations=found.generations,
        seconds=found.seconds,
        stopped_by_budget=found.stopped_by_budget,
        converged=found.converged,
    )

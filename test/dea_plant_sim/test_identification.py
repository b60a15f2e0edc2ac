"""Identification of eq. (15): the loss is zero on the truth and grows off it, the search
recovers a known model's parameters from short noiseless records, and bad input is refused."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dea_plant_sim.identification import (
    IDENTIFY_SEARCH,
    OpenLoopRecord,
    identify,
    loss,
    loss_batch,
    predict,
    predict_batch,
)
from dea_plant_sim.log_search import SearchSettings
from dea_plant_sim.model import DeaModelParams
from dea_plant_sim.plant import simulate_open_loop

# Parameters with distinct effects on short records: d the gain, k the stiffness (at 1-4 Hz
# the slow branches act as springs in parallel with it, so k and k3 only separate over longer
# records), eta3 the creep after the start (tau3 = eta3 / k3 = 1.3 s)
TRUTH = dataclasses.replace(DeaModelParams(), k=40.0, d=0.55, eta3=4.5)
FREE = ("k", "d", "eta3")
DT = 1e-3


def record(frequency: float, periods: float, steps_per_period: int = 10**9) -> OpenLoopRecord:
    """A raised-cosine voltage from rest and the displacement it gives (as a lockstep bag);
    by default simulated one sample per step, as it was made."""
    t = np.arange(0.0, periods / frequency, DT)
    voltage = 1000.0 * np.sqrt(2.0 + 1.5 * np.sin(2 * np.pi * frequency * t - np.pi / 2))
    after = simulate_open_loop(voltage, DT, TRUTH)
    displacement = np.concatenate(([0.0], after[:-1]))
    return OpenLoopRecord(
        voltage, displacement, DT, frequency, f"{frequency:g} Hz", steps_per_period
    )


RECORDS = [record(4.0, 2.0), record(1.0, 2.0)]


def test_the_prediction_of_the_truth_is_the_record() -> None:
    for r in RECORDS:
        assert r.stride == 1
        np.testing.assert_allclose(predict(TRUTH, r), r.displacement, atol=1e-15)
    assert loss(TRUTH, RECORDS) < 1e-9
    assert loss(DeaModelParams(), RECORDS) > 1.0


def test_a_coarse_step_stays_close_on_a_long_record() -> None:
    """0.1 Hz at 1 kHz simulated on 50 ms steps: within 1 % of the range of the exact one."""
    slow = record(0.1, 1.0, steps_per_period=200)
    assert slow.stride == 50
    exact = dataclasses.replace(slow, steps_per_period=10**9)
    span = np.ptp(slow.displacement)
    assert np.max(np.abs(predict(TRUTH, slow) - predict(TRUTH, exact))) < 0.01 * span


def candidates(count: int, seed: int) -> list[DeaModelParams]:
    """Parameter sets a search would try: every parameter within a decade of Table 1."""
    rng = np.random.default_rng(seed)
    base = DeaModelParams()
    return [
        dataclasses.replace(
            base, **{n: getattr(base, n) * 10.0 ** rng.uniform(-1, 1) for n in base.field_names()}
        )
        for _ in range(count)
    ]


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the candidates that pull in
def test_the_batched_prediction_and_loss_equal_one_candidate_at_a_time() -> None:
    """8 candidates within a decade of Table 1 (one pulls in on the coarse record) and the
    truth, on the exact records and on a coarse one (50 ms steps): each prediction within 1e-12
    of predict's, relative to the larger of the record's and the prediction's range, each loss
    within 1e-12 relative of loss's (inf where it is inf)."""
    params = [TRUTH, *candidates(8, seed=35)]
    records = [*RECORDS, record(0.1, 1.0, steps_per_period=200)]
    pulled_in = 0
    for r in records:
        batch = predict_batch(params, r)
        for row, p in zip(batch, params, strict=True):
            try:
                alone = predict(p, r)
            except RuntimeError:
                assert np.isnan(row).any()
                pulled_in += 1
                continue
            # rounding scales with what is computed: a candidate far off predicts far more
            scale = max(np.ptp(r.displacement), np.ptp(alone))
            assert np.abs(row - alone).max() <= 1e-12 * scale
    assert pulled_in == 1
    together = loss_batch(params, records)
    for cost, p in zip(together, params, strict=True):
        try:
            alone = loss(p, records)
        except RuntimeError:
            alone = np.inf
        assert (
            cost == pytest.approx(alone, rel=1e-12, abs=0.0)
            if np.isfinite(alone)
            else (cost == np.inf)
        )


def test_the_search_recovers_a_known_model_from_table_1() -> None:
    """Three parameters, 12-30 % off Table 1, searched within a decade of it: each within 2 %."""
    # the generations, not the wall clock, end this search (a time budget would stop it short
    # on a loaded machine); the budget has a test of its own
    fit = identify(
        RECORDS,
        free=FREE,
        search=dataclasses.replace(IDENTIFY_SEARCH, seed=1, popsize=6, budget=3600.0),
    )
    for name in FREE:
        assert getattr(fit.params, name) == pytest.approx(getattr(TRUTH, name), rel=0.02), name
    for name in set(DeaModelParams.field_names()) - set(FREE):  # the fixed ones untouched
        assert getattr(fit.params, name) == getattr(DeaModelParams(), name)
    assert fit.loss < 0.05


def test_a_loose_tolerance_ends_the_search_as_converged() -> None:
    """tol 0.05: the search ends on its own criterion before its 300 generations, and says it
    converged; the default (1e-8) on the same search runs to its generations instead."""
    loose = identify(
        RECORDS, free=("d",), search=SearchSettings(seed=4, popsize=6, maxiter=300, tol=0.05)
    )
    assert loose.converged
    assert loose.generations < 300
    strict = identify(
        RECORDS,
        free=("d",),
        search=dataclasses.replace(IDENTIFY_SEARCH, seed=4, popsize=6, maxiter=loose.generations),
    )
    assert not strict.converged


def test_the_budget_stops_the_search() -> None:
    generations = []
    fit = identify(
        RECORDS,
        free=FREE,
        search=dataclasses.replace(IDENTIFY_SEARCH, maxiter=100, budget=0.0),
        progress=lambda g, b, s: generations.append(g),
    )
    assert fit.stopped_by_budget
    assert generations == [1]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"free": ["spring"]}, "free must name parameters"),
        ({"bounds_factor": 1.0}, "bounds_factor must be above 1"),
    ],
)
def test_bad_settings_are_refused(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        identify(RECORDS, **kwargs)  # type: ignore[arg-type]


def test_bad_records_are_refused() -> None:
    with pytest.raises(ValueError, match="non-finite"):
        OpenLoopRecord(np.array([1.0, np.nan]), np.zeros(2), DT, 1.0)
    with pytest.raises(ValueError, match="one length"):
        OpenLoopRecord(np.zeros(3), np.zeros(2), DT, 1.0)
    with pytest.raises(ValueError, match="no record"):
        identify([])

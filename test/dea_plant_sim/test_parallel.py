"""Scoring a search's batches here, on local processes and on a real Dask cluster (a scheduler
and workers started as processes of their own) gives the same costs, and the same fit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dea_plant_sim.identification import IDENTIFY_SEARCH, identify
from dea_plant_sim.parallel import ChunkedMap, split

from .test_identification import FREE, RECORDS


def test_split_keeps_every_item_in_order_in_near_equal_chunks() -> None:
    """10 items in 3 chunks: 3, 4, 3 (or so) in order; more chunks than items: one each."""
    chunks = split(list(range(10)), 3)
    assert [x for c in chunks for x in c] == list(range(10))
    assert max(map(len, chunks)) - min(map(len, chunks)) <= 1
    assert split([1, 2], 5) == [[1], [2]]
    assert split([], 4) == []
    with pytest.raises(ValueError, match="parts must be"):
        split([1], 0)


def test_local_processes_give_the_costs_of_this_process_in_order() -> None:
    """Two spawned processes with the shared argument sent once: the same costs, in order (a
    function the processes can import: theirs is the project's environment, not pytest's)."""
    items = [float(x) for x in range(11)]
    here = ChunkedMap(np.multiply, (0.5,))(items)
    with ChunkedMap(np.multiply, (0.5,), workers=2) as there:
        assert there.where == "2 local processes"
        assert np.array_equal(there(items), here)


def test_bad_settings_are_refused_with_the_reason() -> None:
    """workers below 1, or workers and a scheduler together."""
    with pytest.raises(ValueError, match="workers must be"):
        ChunkedMap(np.multiply, (0.0,), workers=0)
    with pytest.raises(ValueError, match="not both"):
        ChunkedMap(np.multiply, (0.0,), workers=2, scheduler="tcp://127.0.0.1:1")


def test_an_unreachable_scheduler_is_a_runtime_error_naming_it() -> None:
    """No cluster at the address: RuntimeError saying so, once the connect timeout is over."""
    with pytest.raises(
        RuntimeError, match=r"cannot reach the Dask scheduler at tcp://127\.0\.0\.1"
    ):
        ChunkedMap(np.multiply, (0.0,), scheduler="tcp://127.0.0.1:9", connect_timeout=1.0)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # candidates that pull in
def test_a_seeded_fit_is_the_same_here_on_processes_and_on_a_dask_cluster(
    dask_scheduler: str,
) -> None:
    """identify with seed 2 on three parameters, a few generations: the fit (every parameter,
    the loss, the evaluations) is identical in this process, on 2 local processes and on a
    Dask scheduler with 2 worker processes."""
    search = dataclasses.replace(IDENTIFY_SEARCH, seed=2, popsize=4, maxiter=4, budget=3600.0)
    here = identify(RECORDS, free=FREE, search=search)
    on_processes = identify(RECORDS, free=FREE, search=search, workers=2)
    on_dask = identify(RECORDS, free=FREE, search=search, scheduler=dask_scheduler)
    # a function the workers can import (theirs is the project's environment, not pytest's)
    with ChunkedMap(np.multiply, (3.0,), scheduler=dask_scheduler) as costs:
        assert costs.parts == 2
        assert np.array_equal(costs([1.0, 2.0, 3.0]), [3.0, 6.0, 9.0])
    for fit in (on_processes, on_dask):
        assert fit.params == here.params
        assert fit.loss == here.loss
        assert fit.evaluations == here.evaluations

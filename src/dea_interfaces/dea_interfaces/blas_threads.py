"""One BLAS thread for a process that steps the plant in real time (ROS-free).

The plant's matrices are 7 x 7 (8 x 8 in the integrator's matrix exponential). OpenBLAS's
threads do not make products of that size faster, and on a busy machine a step waits for them:
beside a CPU hog, a step's p99 grows many times over with two threads and stays near its median
with one (``bench/blas_threads_bench.py`` measures both).
Explicit, not an import side effect: the node runtime and the device emulator call it at start.
"""

from __future__ import annotations

import os

from threadpoolctl import threadpool_limits  # type: ignore[import-untyped]

# a user who set one of these chose the number of threads: it is theirs
USER_SETTINGS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")


def limit_blas_threads() -> bool:
    """Limit this process's BLAS libraries, loaded or to come, to one thread; whether it did.

    It does not if the user set OPENBLAS_NUM_THREADS or OMP_NUM_THREADS. It sets
    OPENBLAS_NUM_THREADS=1 in this process's environment (the children it starts inherit it).
    """
    if any(name in os.environ for name in USER_SETTINGS):
        return False
    # numpy and scipy each bring an OpenBLAS of their own. threadpoolctl reaches those already
    # loaded; OpenBLAS reads the variable when it loads, so it covers those loaded later (a test
    # process that limited, then imported scipy.linalg, ran scipy's with two threads spinning
    # against each other) and this process's children, without importing scipy into every node
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    threadpool_limits(limits=1, user_api="blas")
    return True

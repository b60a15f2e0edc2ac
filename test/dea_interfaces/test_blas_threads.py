"""limit_blas_threads, and packages whose import changes nothing: each case in a fresh
interpreter (thread pools and the environment are per process)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from dea_interfaces.blas_threads import USER_SETTINGS

REPORT = """
import json, os, sys
before = dict(os.environ)
import numpy, scipy.linalg
from threadpoolctl import threadpool_info
for name in sys.argv[1:]:
    __import__(name)
after_import = dict(os.environ)
from dea_interfaces.blas_threads import limit_blas_threads
limited = limit_blas_threads()
print(json.dumps({
    "import_changed_env": before != after_import,
    "limited": limited,
    "threads": sorted({pool["num_threads"] for pool in threadpool_info()
                       if pool["user_api"] == "blas"}),
}))
"""


def report(env: dict[str, str], *imports: str) -> dict[str, object]:
    out = subprocess.run(
        [sys.executable, "-c", REPORT, *imports],
        env=env,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    result: dict[str, object] = json.loads(out)
    return result


def clean_env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k not in USER_SETTINGS}


def test_limit_blas_threads_leaves_every_blas_pool_one_thread() -> None:
    result = report(clean_env())
    assert result["limited"] is True
    assert result["threads"] == [1]


@pytest.mark.parametrize("name", USER_SETTINGS)
def test_limit_blas_threads_leaves_a_users_setting_alone(name: str) -> None:
    result = report({**clean_env(), name: "2"})
    assert result["limited"] is False
    assert result["threads"] == [2]


def test_importing_the_packages_changes_no_environment_variable() -> None:
    """The nodes' packages have no import side effects: OPENBLAS_NUM_THREADS is set by an
    explicit limit_blas_threads() call, never by an import."""
    packages = ("dea_plant_sim", "dea_controller", "dea_hardware", "dea_plant_sim.plant")
    assert report(clean_env(), *packages)["import_changed_env"] is False


LIMIT_FIRST = """
import json
from dea_interfaces.blas_threads import limit_blas_threads
limit_blas_threads()
import numpy, scipy.linalg
from threadpoolctl import threadpool_info
print(json.dumps(sorted({pool["num_threads"] for pool in threadpool_info()})))
"""


def test_the_limit_reaches_numpys_and_scipys_blas_even_when_called_before_they_are_imported() -> (
    None
):
    """numpy and scipy each load an OpenBLAS of their own, scipy's only when scipy.linalg is
    imported: a limit that reached only the libraries already loaded would leave scipy's at
    its default thread count, its threads spinning against each other on a busy machine."""
    out = subprocess.run(
        [sys.executable, "-c", LIMIT_FIRST],
        env=clean_env(),
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    assert json.loads(out) == [1]

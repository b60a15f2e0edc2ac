"""System tests: nodes as separate processes over DDS; the figures they measure are printed
(the ``report`` fixture of test/conftest.py)."""

from __future__ import annotations

import pytest


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if "test/system/" in str(item.fspath).replace("\\", "/"):
            item.add_marker(pytest.mark.system)

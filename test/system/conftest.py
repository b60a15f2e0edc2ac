"""System tests: nodes as separate processes over DDS; the figures they measure are printed."""

from __future__ import annotations

import pytest

REPORT: list[str] = []


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if "test/system/" in str(item.fspath).replace("\\", "/"):
            item.add_marker(pytest.mark.system)


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    if REPORT:
        terminalreporter.section("closed-loop figures measured by the system tests")
        for line in REPORT:
            terminalreporter.write_line(line)


@pytest.fixture
def report() -> list[str]:
    return REPORT

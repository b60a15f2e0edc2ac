"""A burst of bad inputs is logged once, its end once, with the count."""

from dea_controller.loop.faults import BurstLog


def test_one_line_per_burst_start_and_end() -> None:
    lines: list[str] = []
    log = BurstLog(lines.append)
    for _ in range(100):
        log.bad("bad sample")
    log.good("samples")
    log.good("samples")
    log.bad("bad again")
    assert len(lines) == 3
    assert "recovered after 100" in lines[1]
    assert log.total == 101
    assert log.in_burst

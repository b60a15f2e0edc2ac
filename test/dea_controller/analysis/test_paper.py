"""The paper's errors, looked up in one place."""

from __future__ import annotations

from dea_controller.analysis.paper import PAPER_TABLE_3, PAPER_TRIANGLE_PBSMC, paper_errors


def test_sines_give_table_3_triangles_the_section_4_pbsmc_figure_and_the_rest_nothing() -> None:
    assert paper_errors("pid", "sine", 4.0) == (15.95, 10.50) == PAPER_TABLE_3["pid"][4.0]
    assert paper_errors("pbsmc", "sine", 1.0 / 10.0) == (3.55, 0.56)  # a period of 10 s
    assert paper_errors("pbsmc", "sine", 2.0) is None  # not in Table 3
    assert paper_errors("pbsmc", "triangle", 1.0 / 1.2) == PAPER_TRIANGLE_PBSMC
    assert paper_errors("pid", "triangle", 1.0 / 12.0) is None
    assert paper_errors("pbsmc", "step", 1.0) is None

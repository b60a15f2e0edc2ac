"""The paper's figures in one place (ROS-free): its errors, per controller and reference.

Controllers are named as in :mod:`dea_controller.laws.catalogue`. The errors are e_m and
e_rms of eq. (17), in % of the reference's peak-to-peak: Table 3 for sines, Section 4 (Fig. 10)
for triangles.
"""

from __future__ import annotations

from dea_controller.laws.catalogue import OPEN_LOOP, PBSMC, PID

# Table 3 of the paper: (e_m, e_rms) in %, per controller and sine frequency (Hz)
PAPER_TABLE_3: dict[str, dict[float, tuple[float, float]]] = {
    OPEN_LOOP: {0.1: (36.26, 22.73), 0.5: (37.21, 23.11), 1.0: (34.30, 19.81), 4.0: (45.87, 24.46)},
    PID: {0.1: (4.25, 0.62), 0.5: (5.76, 1.75), 1.0: (7.12, 3.43), 4.0: (15.95, 10.50)},
    PBSMC: {0.1: (3.55, 0.56), 0.5: (4.26, 0.86), 1.0: (4.81, 1.24), 4.0: (8.72, 3.88)},
}
# Section 4, Fig. 10: PBSMC on triangles (periods 12 s and 1.2 s), e_m and e_rms in % (the paper
# gives one pair for both)
PAPER_TRIANGLE_PBSMC = (6.08, 1.59)


def paper_errors(controller: str, waveform: str, frequency: float) -> tuple[float, float] | None:
    """The paper's (e_m, e_rms), %, for ``controller`` on that reference (Hz), if it gives them."""
    if waveform == "sine":
        return PAPER_TABLE_3.get(controller, {}).get(round(frequency, 6))
    if waveform == "triangle" and controller == PBSMC:
        return PAPER_TRIANGLE_PBSMC
    return None

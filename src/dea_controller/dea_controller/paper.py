"""The paper's experiment in one place (ROS-free): its controllers by name, and its errors.

A controller has one name everywhere: ``none`` (open loop), ``pid`` or ``pbsmc``, as the sweep's
``--controllers`` takes it and as a bag's ``custom_data`` records it. Each runs as a node of its
own (:data:`CONTROLLER_EXECUTABLES`), and tables and figures call it by its label
(:data:`CONTROLLER_LABELS`).

The errors are e_m and e_rms of eq. (17), in % of the reference's peak-to-peak: Table 3 for
sines, Section 4 (Fig. 10) for triangles.
"""

from __future__ import annotations

OPEN_LOOP = "none"
CONTROLLERS = (OPEN_LOOP, "pid", "pbsmc")
CONTROLLER_EXECUTABLES = {
    OPEN_LOOP: "open_loop_controller",
    "pid": "pid_controller",
    "pbsmc": "pbsmc_controller",
}
CONTROLLER_OF_EXECUTABLE = {node: name for name, node in CONTROLLER_EXECUTABLES.items()}
CONTROLLER_LABELS = {OPEN_LOOP: "None (open loop)", "pid": "PID", "pbsmc": "PBSMC"}

# Table 3 of the paper: (e_m, e_rms) in %, per controller and sine frequency (Hz)
PAPER_TABLE_3: dict[str, dict[float, tuple[float, float]]] = {
    OPEN_LOOP: {0.1: (36.26, 22.73), 0.5: (37.21, 23.11), 1.0: (34.30, 19.81), 4.0: (45.87, 24.46)},
    "pid": {0.1: (4.25, 0.62), 0.5: (5.76, 1.75), 1.0: (7.12, 3.43), 4.0: (15.95, 10.50)},
    "pbsmc": {0.1: (3.55, 0.56), 0.5: (4.26, 0.86), 1.0: (4.81, 1.24), 4.0: (8.72, 3.88)},
}
# Section 4, Fig. 10: PBSMC on triangles (periods 12 s and 1.2 s), e_m and e_rms in % (the paper
# gives one pair for both)
PAPER_TRIANGLE_PBSMC = (6.08, 1.59)


def paper_errors(controller: str, waveform: str, frequency: float) -> tuple[float, float] | None:
    """The paper's (e_m, e_rms), %, for ``controller`` on that reference (Hz), if it gives them."""
    if waveform == "sine":
        return PAPER_TABLE_3.get(controller, {}).get(round(frequency, 6))
    if waveform == "triangle" and controller == "pbsmc":
        return PAPER_TRIANGLE_PBSMC
    return None

"""What the gain search is scored on: periodic references on plants, lockstep or replaying latency.

The *training* cases (:func:`training_cases`) are what the search sees; the *held-out* ones
(:func:`held_out_cases`) score the gains it found on what it never saw. Each case runs in
lockstep and under the two wall-clock latency profiles measured on this project's loops
(``latency_profiles/``), each profile in several draws.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

from dea_controller.analysis.identify_cli import plant_params_file
from dea_controller.loop.latency_profile import LatencyProfile
from dea_controller.loop.reference import SineTrajectory, Trajectory, TriangleTrajectory
from dea_controller.loop.voltage_map import VoltageMap
from dea_plant_sim.model import DeaModelParams

AMPLITUDE, OFFSET = 1.0e-4, 1.5e-4  # m: the reference generator's defaults
VOLTAGE_MAP = VoltageMap()
SAMPLE_RATE = 1000.0  # Hz: every case's, as the nodes' default
PROFILES = Path(__file__).parent / "latency_profiles"
WALL_CLOCK_PROFILES = ("plant_sim_realtime", "emulated_rig")
# Three draws of each profile's latencies and misses. Scored on one, the search fitted that
# draw: PBSMC's best training cost was 0.142 at the gains it found and 0.193 at the same gains
# rounded to three significant figures (e_m, a maximum, follows the draws' worst moment).
LATENCY_SEEDS = (0, 1, 2)
# Draws the search never saw: the worst of e_m over a few draws is what the search minimises, so
# its figure flatters the gains it found (0.140 for PID's, 0.19-0.20 for the same gains rounded
# to three or four figures); these tell what the gains hold on new draws.
FRESH_SEEDS = tuple(range(10, 20))


@dataclass(frozen=True)
class Case:
    """One scored run: a periodic reference on a plant, in lockstep or with a latency profile."""

    name: str
    trajectory: Trajectory
    period: float  # s: the errors are taken over whole periods after the first
    periods: int  # measured
    plant: DeaModelParams
    profile: LatencyProfile | None = None  # None: lockstep
    # the latency draws' seeds: a case under a profile is scored on its worst draw
    seeds: tuple[int, ...] = (0,)

    @property
    def condition(self) -> str:
        """``lockstep`` or the profile's name."""
        return "lockstep" if self.profile is None else self.profile.name


@cache
def latency_profile(name: str) -> LatencyProfile:
    """A profile shipped in ``latency_profiles/`` (measured; each says where and when)."""
    return LatencyProfile.load(PROFILES / f"{name}.json")


def _shipped_plant(name: str) -> DeaModelParams:
    share = Path(get_package_share_directory("dea_plant_sim"))
    return plant_params_file(share / "config" / f"{name}.yaml")


@cache
def perturbed_plant() -> DeaModelParams:
    """The plant of ``dea_plant_sim/config/perturbed_plant.yaml``: Table 1 moved by 2-33 %."""
    return _shipped_plant("perturbed_plant")


@cache
def weak_plant() -> DeaModelParams:
    """The plant of ``dea_plant_sim/config/weak_plant.yaml``, for training.

    Eleven parameters moved by 8-15 %, the actuation down, so the reference's peak needs 97 %
    of the amplifier's voltage (Table 1: 86 %). Training on Table 1 alone, the search lowered
    PBSMC's force bound below the amplifier's force, which costs nothing there and binds on
    any plant that needs the full stroke (held out: the perturbed plant, e_m 7.2 -> 17.0 %).
    """
    return _shipped_plant("weak_plant")


def _under_every_condition(
    name: str, trajectory: Trajectory, period: float, periods: int, plant: DeaModelParams
) -> list[Case]:
    profiles = (None, *(latency_profile(p) for p in WALL_CLOCK_PROFILES))
    return [
        Case(
            f"{name}, {'lockstep' if p is None else p.name}",
            trajectory,
            period,
            periods,
            plant,
            p,
            (0,) if p is None else LATENCY_SEEDS,
        )
        for p in profiles
    ]


def _sine(frequency: float, plant: DeaModelParams, label: str = "") -> list[Case]:
    periods = max(1, math.ceil(0.5 * frequency))  # at least half a second measured
    return _under_every_condition(
        f"sine {frequency:g} Hz{label}",
        SineTrajectory(AMPLITUDE, OFFSET, frequency),
        1.0 / frequency,
        periods,
        plant,
    )


def training_cases() -> list[Case]:
    """Sines at 0.5, 1 and 4 Hz on Table 1 and at 1 and 4 Hz on :func:`weak_plant`.

    Each in lockstep and under both latency profiles.
    """
    table_1 = DeaModelParams()
    return [
        *(c for f in (0.5, 1.0, 4.0) for c in _sine(f, table_1)),
        *(c for f in (1.0, 4.0) for c in _sine(f, weak_plant(), ", weak plant")),
    ]


def held_out_cases() -> list[Case]:
    """What the search never sees, each in lockstep and under both latency profiles.

    Sines at 0.2 and 2 Hz, a 1.2 s triangle, and the perturbed plant at 1 and 4 Hz.
    """
    table_1 = DeaModelParams()
    return [
        *_sine(0.2, table_1),
        *_sine(2.0, table_1),
        *_under_every_condition(
            "triangle 1.2 s", TriangleTrajectory(AMPLITUDE, OFFSET, 1.2), 1.2, 1, table_1
        ),
        *_sine(1.0, perturbed_plant(), ", perturbed plant"),
        *_sine(4.0, perturbed_plant(), ", perturbed plant"),
    ]


def with_seeds(cases: Sequence[Case], seeds: tuple[int, ...]) -> list[Case]:
    """The cases with other latency draws (lockstep ones unchanged: they have one run)."""
    return [c if c.profile is None else dataclasses.replace(c, seeds=seeds) for c in cases]

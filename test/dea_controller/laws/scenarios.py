"""Closed-loop scenarios shared by the controller tests (ROS-free)."""

from __future__ import annotations

import numpy as np

from dea_controller.laws import PbsmcController, PbsmcGains, PidController, PidGains
from dea_controller.laws.base import Controller
from dea_controller.laws.pid import OutputLimits
from dea_controller.loop.closed_loop import LoopRecord, simulate
from dea_controller.loop.reference import StepTrajectory
from dea_controller.loop.voltage_map import VoltageMap

VOLTAGE_MAP = VoltageMap()
# A large step for a small force bound: the output sits at the bound for about a second while
# the actuator creeps towards the target (the "long saturation" of Kikuuwe et al. 2010).
SATURATING_BOUND = 0.2 * VOLTAGE_MAP.max_force  # N
SATURATING_STEP = 0.05e-3  # m
SHARED_GAINS = {"kp": 65.0, "ki": 1.0e5, "kd": 0.7}


def pbsmc_with_small_bound() -> PbsmcController:
    return PbsmcController(PbsmcGains(lambda_=0.002, force_bound=SATURATING_BOUND, **SHARED_GAINS))


def pid_with_small_bound(*, anti_windup: bool) -> PidController:
    limits = OutputLimits(-SATURATING_BOUND, SATURATING_BOUND)
    return PidController(PidGains(**SHARED_GAINS), limits, anti_windup=anti_windup)


def step_response(controller: Controller, duration: float = 6.0) -> LoopRecord:
    return simulate(controller, StepTrajectory(SATURATING_STEP, 0.0, 0.0), duration)


def overshoot_percent(record: LoopRecord) -> float:
    return float((np.max(record.measurement) - SATURATING_STEP) / SATURATING_STEP * 100.0)

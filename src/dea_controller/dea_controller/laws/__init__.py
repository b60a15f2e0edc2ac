"""The control laws, behind one interface (:class:`~.base.Controller`)."""

from dea_controller.laws.base import Controller, ControllerTerms
from dea_controller.laws.open_loop import OpenLoopController
from dea_controller.laws.pbsmc import PbsmcController, PbsmcGains
from dea_controller.laws.pid import PidController, PidGains

__all__ = [
    "Controller",
    "ControllerTerms",
    "OpenLoopController",
    "PbsmcController",
    "PbsmcGains",
    "PidController",
    "PidGains",
]

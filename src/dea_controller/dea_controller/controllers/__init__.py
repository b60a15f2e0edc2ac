"""The control laws, behind one interface (:class:`~.base.Controller`)."""

from dea_controller.controllers.base import Controller, ControllerTerms
from dea_controller.controllers.open_loop import OpenLoopController
from dea_controller.controllers.pbsmc import PbsmcController, PbsmcGains
from dea_controller.controllers.pid import PidController, PidGains

__all__ = [
    "Controller",
    "ControllerTerms",
    "OpenLoopController",
    "PbsmcController",
    "PbsmcGains",
    "PidController",
    "PidGains",
]

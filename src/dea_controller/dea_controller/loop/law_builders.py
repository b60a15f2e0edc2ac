"""Each control law's ROS parameters, and how a controller is built from them (ROS-free).

A controller node declares :attr:`ControllerBuilder.parameters` and builds its controller
with :meth:`ControllerBuilder.build`; the tuner builds the controllers it simulates the same
way, from the same defaults (:func:`build_controller`).

The open loop's command is the static inverse of the quasi-static voltage-displacement map of
the model of eq. (15): at equilibrium k x = U^2 (b x^2 + c x + d), so
U = sqrt(k x_d / (b x_d^2 + c x_d + d)). Its four parameters have the names and units of
``plant_sim``'s (the paper's Table 1), so one parameter file can configure both.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Protocol

from dea_controller.laws.base import Controller
from dea_controller.laws.batch import BatchController
from dea_controller.laws.catalogue import OPEN_LOOP, PBSMC, PID
from dea_controller.laws.open_loop import OpenLoopController
from dea_controller.laws.pbsmc import (
    DEFAULT_PBSMC_GAINS,
    PbsmcBatch,
    PbsmcController,
    PbsmcGains,
)
from dea_controller.laws.pid import (
    DEFAULT_PID_GAINS,
    OutputLimits,
    PidBatch,
    PidController,
    PidGains,
)
from dea_controller.loop.voltage_map import VoltageMap
from dea_interfaces.parameters import (
    NON_NEGATIVE,
    POSITIVE,
    ParameterSpec,
    ParameterValue,
    Range,
)
from dea_plant_sim.model import MODEL_RANGES, DeaModelParams, quasi_static_voltage

ParameterValues = Mapping[str, ParameterValue]


def _coupling_gains(
    defaults: PbsmcGains | PidGains, of: str, allowed: Range
) -> tuple[ParameterSpec, ...]:
    """``kp``, ``ki``, ``kd`` of a PID coupling (PBSMC's proxy coupling is one too)."""
    return tuple(
        ParameterSpec(name, getattr(defaults, name), f"{term} gain{of}", unit=unit, allowed=allowed)
        for name, term, unit in (
            ("kp", "proportional", "N/m"),
            ("ki", "integral", "N/(m s)"),
            ("kd", "derivative", "N s/m"),
        )
    )


class ControllerBuilder(Protocol):
    """What a node needs of a control law: its parameters, and how to build its controller."""

    @property
    def kind(self) -> str:
        """The law's name, as in ``ControllerState.controller``."""

    @property
    def parameters(self) -> Sequence[ParameterSpec]:
        """The law's own parameters."""

    def build(self, values: ParameterValues, voltage_map: VoltageMap) -> Controller:
        """A controller from parameter values; ValueError names a bad value."""

    def update(
        self, controller: Controller, values: ParameterValues, voltage_map: VoltageMap
    ) -> None:
        """Apply changed values to a running controller; ValueError names a bad value."""

    def caveats(self, values: ParameterValues, voltage_map: VoltageMap) -> tuple[str, ...]:
        """What the law does differently from what the values ask for, one line each."""


class PbsmcBuilder:
    """Parameters ``lambda_`` (s), ``force_bound`` (N), ``kp``, ``ki``, ``kd`` (SI).

    The law's bound is F or the force the amplifier delivers at ``max_voltage``, whichever is
    lower: a proxy told of force the actuator cannot give winds up as an unbounded integrator
    would (its overdamped recovery needs the real bound). A lower ``max_voltage`` therefore
    lowers the bound at once; it is never refused for the sake of F.
    """

    kind = PBSMC
    parameters = (
        ParameterSpec(
            "lambda_",
            DEFAULT_PBSMC_GAINS.lambda_,
            "lambda, sliding-manifold time constant",
            unit="s",
            allowed=POSITIVE,
        ),
        ParameterSpec(
            "force_bound",
            DEFAULT_PBSMC_GAINS.force_bound,
            "F, bound of the output |f|",
            unit="N",
            allowed=POSITIVE,
        ),
        *_coupling_gains(DEFAULT_PBSMC_GAINS, " of the proxy coupling", POSITIVE),
    )

    @staticmethod
    def gains(values: ParameterValues) -> PbsmcGains:
        """Gains from parameter values; ValueError if any is not positive."""
        return PbsmcGains(
            lambda_=float(values["lambda_"]),
            force_bound=float(values["force_bound"]),
            kp=float(values["kp"]),
            ki=float(values["ki"]),
            kd=float(values["kd"]),
        )

    @staticmethod
    def bounded_gains(values: ParameterValues, voltage_map: VoltageMap) -> PbsmcGains:
        """The gains with F no higher than the force at max_voltage (the law's real bound)."""
        gains = PbsmcBuilder.gains(values)
        if gains.force_bound > voltage_map.max_force:
            return dataclasses.replace(gains, force_bound=voltage_map.max_force)
        return gains

    @staticmethod
    def lower_bound(gains: PbsmcGains, voltage_map: VoltageMap) -> float:
        """The force of min_voltage (0 N at 0 V): the proxy is told the actuator cannot pull."""
        return max(-gains.force_bound, voltage_map.min_force)

    def build(self, values: ParameterValues, voltage_map: VoltageMap) -> Controller:
        """A PBSMC controller with the parameter values."""
        gains = self.bounded_gains(values, voltage_map)
        return PbsmcController(gains, lower_bound=self.lower_bound(gains, voltage_map))

    def update(
        self, controller: Controller, values: ParameterValues, voltage_map: VoltageMap
    ) -> None:
        """New gains for the running controller."""
        assert isinstance(controller, PbsmcController)
        gains = self.bounded_gains(values, voltage_map)
        controller.set_gains(gains, lower_bound=self.lower_bound(gains, voltage_map))

    def caveats(self, values: ParameterValues, voltage_map: VoltageMap) -> tuple[str, ...]:
        """A line when F is above the amplifier's force, saying the bound used."""
        asked = float(values["force_bound"])
        if asked <= voltage_map.max_force:
            return ()
        return (
            f"force_bound {asked:g} N is more than the amplifier delivers at max_voltage "
            f"{voltage_map.max_voltage:g} V ({voltage_map.max_force:.6g} N): the law's bound is "
            f"{voltage_map.max_force:.6g} N",
        )


class PidBuilder:
    """Parameters ``kp``, ``ki``, ``kd`` (SI), ``anti_windup``, ``derivative_time_constant``.

    The output limits are not parameters of their own: they are the forces of the voltage
    limits (``min_voltage``, ``max_voltage``) under the voltage map, so anti-windup acts exactly
    where the amplifier saturates.
    """

    kind = PID
    parameters = (
        *_coupling_gains(DEFAULT_PID_GAINS, "", NON_NEGATIVE),
        ParameterSpec(
            "anti_windup", True, "stop integrating into a saturated output", read_only=True
        ),
        ParameterSpec(
            "derivative_time_constant",
            0.0,
            "low-pass time constant of the D term, 0 = none",
            read_only=True,
            unit="s",
            allowed=NON_NEGATIVE,
        ),
    )

    @staticmethod
    def gains(values: ParameterValues) -> PidGains:
        """Gains from parameter values; ValueError if any is negative."""
        return PidGains(kp=float(values["kp"]), ki=float(values["ki"]), kd=float(values["kd"]))

    @staticmethod
    def limits(voltage_map: VoltageMap) -> OutputLimits:
        """The output interval the amplifier can deliver, N."""
        return OutputLimits(voltage_map.min_force, voltage_map.max_force)

    def build(self, values: ParameterValues, voltage_map: VoltageMap) -> Controller:
        """A PID controller with the parameter values."""
        return PidController(
            self.gains(values),
            self.limits(voltage_map),
            anti_windup=bool(values["anti_windup"]),
            derivative_time_constant=float(values["derivative_time_constant"]),
        )

    def update(
        self, controller: Controller, values: ParameterValues, voltage_map: VoltageMap
    ) -> None:
        """New gains and limits for the running controller."""
        assert isinstance(controller, PidController)
        if (
            bool(values["anti_windup"]) != controller.anti_windup
            or float(values["derivative_time_constant"]) != controller.derivative_time_constant
        ):
            msg = "anti_windup and derivative_time_constant can only be set at start-up"
            raise ValueError(msg)
        gains, limits = self.gains(values), self.limits(voltage_map)
        controller.gains = gains
        controller.limits = limits

    def caveats(self, values: ParameterValues, voltage_map: VoltageMap) -> tuple[str, ...]:
        """None: the law does what its values say."""
        return ()


_TABLE_1 = DeaModelParams()


class OpenLoopBuilder:
    """Parameters ``k`` (N/m), ``b``, ``c``, ``d`` (the paper's units, Table 1 defaults)."""

    kind = OPEN_LOOP
    parameters = (
        *(
            ParameterSpec(
                name, getattr(_TABLE_1, name), description, unit=unit, allowed=MODEL_RANGES[name]
            )
            for name, unit, description in (
                ("k", "N/m", "static stiffness k of eq. (15)"),
                ("b", "mN/(kV^2 mm^2)", "b of eq. (14)"),
                ("c", "mN/(kV^2 mm)", "c of eq. (14)"),
                ("d", "mN/kV^2", "d of eq. (14)"),
            )
        ),
    )

    @staticmethod
    def _model(values: ParameterValues) -> DeaModelParams:
        model = DeaModelParams(
            k=float(values["k"]), b=float(values["b"]), c=float(values["c"]), d=float(values["d"])
        )
        model.validate()
        return model

    def build(self, values: ParameterValues, voltage_map: VoltageMap) -> Controller:
        """The static inverse of the model with the parameter values."""
        model = self._model(values).to_si()
        return OpenLoopController(
            lambda position: voltage_map.force(quasi_static_voltage(position, model))
        )

    def update(
        self, controller: Controller, values: ParameterValues, voltage_map: VoltageMap
    ) -> None:
        """Replace the static inverse of the running controller."""
        assert isinstance(controller, OpenLoopController)
        model = self._model(values).to_si()
        controller.static_inverse = lambda position: voltage_map.force(
            quasi_static_voltage(position, model)
        )

    def caveats(self, values: ParameterValues, voltage_map: VoltageMap) -> tuple[str, ...]:
        """None: the law does what its values say."""
        return ()


BUILDERS: dict[str, ControllerBuilder] = {
    PBSMC: PbsmcBuilder(),
    PID: PidBuilder(),
    OPEN_LOOP: OpenLoopBuilder(),
}


def build_controller(
    controller: str, values: ParameterValues, voltage_map: VoltageMap | None = None
) -> Controller:
    """A controller named as in the catalogue, from ``values`` over its parameters' defaults."""
    law = BUILDERS[controller]
    defaults = {spec.name: spec.default for spec in law.parameters}
    return law.build(
        {**defaults, **values}, voltage_map if voltage_map is not None else VoltageMap()
    )


def build_batch_controller(
    controller: str, gain_sets: Sequence[ParameterValues], voltage_map: VoltageMap | None = None
) -> BatchController:
    """One loop per set of ``gain_sets`` (each over the defaults), for batch_loop.simulate_batch.

    Each loop's law is built (and validated) as :func:`build_controller` builds it, so a loop of
    the batch is the controller a node with those parameters runs. The open loop has no
    batched form (it has no state, and nothing to search): ValueError.

    """
    controllers = [build_controller(controller, values, voltage_map) for values in gain_sets]
    if controller == PBSMC:
        return PbsmcBatch([c for c in controllers if isinstance(c, PbsmcController)])
    if controller == PID:
        return PidBatch([c for c in controllers if isinstance(c, PidController)])
    msg = f"{controller} has no batched form (there is one for {PBSMC} and {PID})"
    raise ValueError(msg)

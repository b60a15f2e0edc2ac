"""Many DEA plants at once: eq. (15) vectorised over a batch of parameter sets (ROS-free).

Identification and gain searches evaluate hundreds of plants per generation; stepping them one
at a time spends most of the time in Python and in scipy's per-call overhead (about 0.1-0.2 ms
per :meth:`~dea_plant_sim.plant.DeaPlant.step`). Here a batch of B plants advances together,
each by the same exponential Rosenbrock-Euler step as
:class:`~dea_plant_sim.integrator.ExponentialEulerStepper` (the last column of the exponential
of the augmented matrix ``h [[J, f0], [0, 0]]``), computed for the whole batch by the compiled
loop of :mod:`dea_plant_sim.batch_kernel`; a whole run of steps is one call
(:meth:`BatchedDeaPlant.run`).

Each plant's result depends only on its own parameters and inputs, never on the rest of the
batch, so a batch split across processes or machines gives the same numbers. They equal the
one-at-a-time simulation to rounding (the tests hold them to 1e-12 of the displacement's
range).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dea_interfaces.contract import DEFAULT_MAX_VOLTAGE
from dea_plant_sim import batch_kernel
from dea_plant_sim.model import (
    BRANCH_COUNT,
    POSITION_INDEX,
    STATE_SIZE,
    VELOCITY_INDEX,
    DeaModelParams,
    SiParams,
)
from dea_plant_sim.plant import validate_voltage_limits

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class BatchParams:
    """The SI parameters of B plants (:class:`~dea_plant_sim.model.SiParams`), as arrays.

    Attributes:
        mass: (B,) kg.
        k: (B,) N/m.
        eta0: (B,) N s/m.
        branch_stiffness: (B, 4) N/m, k1..k4.
        branch_damping: (B, 4) N s/m, eta1..eta4.
        b: (B,) N/(V^2 m^2).
        c: (B,) N/(V^2 m).
        d: (B,) N/V^2.
        external_force: (B,) N.

    """

    mass: FloatArray
    k: FloatArray
    eta0: FloatArray
    branch_stiffness: FloatArray
    branch_damping: FloatArray
    b: FloatArray
    c: FloatArray
    d: FloatArray
    external_force: FloatArray

    @classmethod
    def from_si(cls, params: Sequence[SiParams]) -> BatchParams:
        """Stack SI parameter sets; ValueError if there are none."""
        if not params:
            msg = "a batch needs at least one parameter set"
            raise ValueError(msg)

        def column(name: str) -> FloatArray:
            return np.array([getattr(p, name) for p in params], dtype=np.float64)

        return cls(
            mass=column("mass"),
            k=column("k"),
            eta0=column("eta0"),
            branch_stiffness=column("branch_stiffness"),
            branch_damping=column("branch_damping"),
            b=column("b"),
            c=column("c"),
            d=column("d"),
            external_force=column("external_force"),
        )

    @classmethod
    def from_model(cls, params: Sequence[DeaModelParams]) -> BatchParams:
        """Validate and convert parameter sets in the paper's units (ValueError names a field)."""
        return cls.from_si([p.to_si() for p in params])

    @property
    def size(self) -> int:
        """B, the number of plants."""
        return int(self.mass.shape[0])

    def take(self, index: NDArray[np.intp]) -> BatchParams:
        """The plants at ``index``, in its order (repeats allowed)."""
        return BatchParams(
            **{f.name: getattr(self, f.name)[index] for f in dataclasses.fields(self)}
        )


def constant_jacobian(p: BatchParams) -> FloatArray:
    """The entries of eq. (A.2)'s Jacobian that depend on neither state nor voltage, (B, 6, 6).

    Every entry but d(x'')/dx (which holds dF/dx = U^2 (2 b x + c) of eq. (14), minus k).
    """
    jac = np.zeros((p.size, STATE_SIZE, STATE_SIZE), dtype=np.float64)
    rows = np.arange(BRANCH_COUNT)
    # rows 1-4 of (A.2): z_i' = z6 - (k_i / eta_i) z_i; row 6: -(1/m) sum k_i z_i
    jac[:, rows, rows] = -p.branch_stiffness / p.branch_damping
    jac[:, :BRANCH_COUNT, VELOCITY_INDEX] = 1.0
    jac[:, VELOCITY_INDEX, :BRANCH_COUNT] = -p.branch_stiffness / p.mass[:, None]
    # row 5 of (A.2): z5' = z6
    jac[:, POSITION_INDEX, VELOCITY_INDEX] = 1.0
    jac[:, VELOCITY_INDEX, VELOCITY_INDEX] = -p.eta0 / p.mass
    return jac


def _velocity_scales(p: BatchParams) -> FloatArray:
    """A power of two near each plant's sqrt(max stiffness / m) (1/s).

    The augmented matrix's velocity row holds -h k_i / m (up to about 440 for Table 1 at
    1 ms) and its velocity column h: measuring the velocity in units of this scale balances
    the two (exactly, a power of two) and brings the matrix's norm from hundreds to about ten,
    which saves the exponential most of its squarings.
    """
    stiffest = np.maximum(p.k, p.branch_stiffness.max(axis=1))
    exponents = np.round(0.5 * np.log2(stiffest / p.mass)).astype(np.int64)
    return np.asarray(np.ldexp(1.0, exponents), dtype=np.float64)


def lane_order(p: BatchParams) -> NDArray[np.intp]:
    """The plants in the order the compiled step takes them (indices into the batch).

    By the norm of their balanced constant Jacobian (1/s), so that plants side by side ask
    for alike numbers of squarings. Only speed depends on it: each plant's numbers are its
    own (:mod:`~dea_plant_sim.batch_kernel`).
    """
    jac = constant_jacobian(p)
    scales = _velocity_scales(p)
    jac[:, :, VELOCITY_INDEX] *= scales[:, None]
    jac[:, VELOCITY_INDEX, :] /= scales[:, None]
    return np.argsort(np.abs(jac).sum(axis=1).max(axis=1), kind="stable")


def lane_table(p: BatchParams) -> FloatArray:
    """The compiled step's parameters, one column per plant: (batch_kernel.TABLE_ROWS, B)."""
    table = np.empty((batch_kernel.TABLE_ROWS, p.size), dtype=np.float64)
    table[batch_kernel.MASS] = p.mass
    table[batch_kernel.SPRING] = p.k
    table[batch_kernel.DAMPING] = p.eta0
    stiffness = batch_kernel.BRANCH_STIFFNESS
    rate = batch_kernel.BRANCH_RATE
    table[stiffness : stiffness + BRANCH_COUNT] = p.branch_stiffness.T
    table[rate : rate + BRANCH_COUNT] = (p.branch_stiffness / p.branch_damping).T
    table[batch_kernel.FORCE_B] = p.b
    table[batch_kernel.FORCE_C] = p.c
    table[batch_kernel.FORCE_D] = p.d
    table[batch_kernel.EXTERNAL_FORCE] = p.external_force
    table[batch_kernel.VELOCITY_SCALE] = _velocity_scales(p)
    return table


class BatchedDeaPlant:
    """B plants of eq. (15) stepped together, each behind its amplifier's limits.

    The batched :class:`~dea_plant_sim.plant.DeaPlant` (true positions; no sensor): each step
    clips each plant's command to [min_voltage, max_voltage] (a non-finite command is 0 V),
    holds it over the step and advances every state. A plant whose state becomes non-finite
    (pull-in) is marked in :attr:`failed` and its state kept as NaN from then on; the others
    go on.

    Args:
        params: The plants' parameters in the paper's units (validated), or a BatchParams.
        min_voltage: Lowest amplifier output (V).
        max_voltage: Highest amplifier output (V).

    """

    def __init__(
        self,
        params: Sequence[DeaModelParams] | BatchParams,
        *,
        min_voltage: float = 0.0,
        max_voltage: float = DEFAULT_MAX_VOLTAGE,
    ) -> None:
        """Validate, and put every plant at rest at zero."""
        validate_voltage_limits(min_voltage, max_voltage)
        self._params = params if isinstance(params, BatchParams) else BatchParams.from_model(params)
        # the compiled step's lanes take the plants in this order; everything here is kept in
        # it, and given out in the caller's
        self._order = lane_order(self._params)
        self._caller_order = np.argsort(self._order)
        self._table = lane_table(self._params.take(self._order))
        self.min_voltage = float(min_voltage)
        self.max_voltage = float(max_voltage)
        self._state: FloatArray = np.zeros((STATE_SIZE, self._params.size), dtype=np.float64)
        self._failed: BoolArray = np.zeros(self._params.size, dtype=bool)

    @property
    def size(self) -> int:
        """B, the number of plants."""
        return self._params.size

    @property
    def params(self) -> BatchParams:
        """The plants' SI parameters."""
        return self._params

    def _applied(self, voltages: FloatArray) -> FloatArray:
        """Each command within the amplifier's limits (a non-finite one is 0 V)."""
        return np.clip(
            np.where(np.isfinite(voltages), voltages, 0.0), self.min_voltage, self.max_voltage
        )

    def _advance(self, voltages: FloatArray, lengths: FloatArray) -> FloatArray:
        """Steps of (S, B) voltages (V) and lengths (s); the positions after each (S, B) m.

        Both in the caller's order of plants.
        """
        order = self._order
        positions = np.empty(voltages.shape, dtype=np.float64)
        batch_kernel.run(
            self._state,
            self._table,
            np.ascontiguousarray(self._applied(voltages)[:, order]),
            np.ascontiguousarray(lengths[:, order]),
            positions,
        )
        self._failed |= np.isnan(self._state).any(axis=0)
        return positions[:, self._caller_order]

    def step(self, voltage: ArrayLike, dt: ArrayLike) -> None:
        """Apply each plant's command (V: one for all, or (B,)) for ``dt`` s (one or (B,)).

        A plant given ``dt`` 0 stays where it is (a batch of runs of unequal lengths).
        """
        lengths = np.asarray(dt, dtype=np.float64)
        if not (np.all(np.isfinite(lengths)) and np.all(lengths >= 0.0) and np.any(lengths > 0)):
            msg = f"dt must be finite and >= 0, and not all 0, got {dt!r}"
            raise ValueError(msg)
        shape = (1, self.size)
        command = np.broadcast_to(np.asarray(voltage, dtype=np.float64), shape)
        self._advance(command, np.broadcast_to(lengths, shape))

    def run(self, voltages: ArrayLike, lengths: ArrayLike) -> FloatArray:
        """Apply S commands in turn, each held for its length; the positions after each (m).

        ``voltages``: V, one sequence for every plant (S,) or one per plant (B, S);
        ``lengths``: s, one for every step or one per step (S,), finite and > 0. Returns (B, S),
        NaN for a plant from the step it failed at. One compiled call for the whole run: what
        :meth:`step` S times gives.
        """
        commands = np.asarray(voltages, dtype=np.float64)
        if commands.ndim == 1:
            commands = np.broadcast_to(commands, (self.size, commands.shape[0]))
        if commands.ndim != 2 or commands.shape[0] != self.size:
            msg = f"voltages must be (S,) or ({self.size}, S), got shape {commands.shape}"
            raise ValueError(msg)
        steps = np.broadcast_to(np.asarray(lengths, dtype=np.float64), commands.shape[1:])
        if not (np.all(np.isfinite(steps)) and np.all(steps > 0.0)):
            msg = f"lengths must be finite and > 0, got {lengths!r}"
            raise ValueError(msg)
        each = np.broadcast_to(steps[:, None], commands.shape[::-1])
        return np.ascontiguousarray(self._advance(commands.T, each).T)

    @property
    def state(self) -> FloatArray:
        """Copy of the states (B, 6), ``[z1, z2, z3, z4, x, x']`` each (m, m/s)."""
        return np.ascontiguousarray(self._state[:, self._caller_order].T)

    @property
    def position(self) -> FloatArray:
        """True displacements x (B,) (m); NaN for a failed plant."""
        return np.asarray(self._state[POSITION_INDEX, self._caller_order], dtype=np.float64)

    @property
    def failed(self) -> BoolArray:
        """Plants whose state became non-finite (B,)."""
        return self._failed[self._caller_order]

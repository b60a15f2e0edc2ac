"""Many DEA plants at once: eq. (15) vectorised over a batch of parameter sets (ROS-free).

Identification and gain searches evaluate hundreds of plants per generation; stepping them one
at a time spends most of the time in Python and in scipy's per-call overhead (about 0.1-0.2 ms
per :meth:`~dea_plant_sim.plant.DeaPlant.step`). Here a batch of B plants advances together:
the state is a (B, 6) array, and each step is the same exponential Rosenbrock-Euler step as
:class:`~dea_plant_sim.integrator.ExponentialEulerStepper` (the last column of the exponential
of the augmented matrix ``h [[J, f0], [0, 0]]``), with the exponential computed for the whole
batch by :func:`expm_batch` in a few stacked matrix products.

Each plant's result depends only on its own parameters and inputs, never on the rest of the
batch (every reduction is per plant), so a batch split across processes or machines gives the
same numbers. They equal the one-at-a-time simulation to rounding (the tests hold them to
1e-12 of the displacement's range).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dea_interfaces.contract import DEFAULT_MAX_VOLTAGE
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

# Taylor series of the exponential: the degree, and the 1-norm the matrix is scaled down to
# (by halvings) before it is summed. The remainder is below ||A||^(m+1) e^||A|| / (m+1)!, about
# 2e-17 for m = 18 and ||A|| <= 1: under a double's rounding.
_TAYLOR_DEGREE = 18
_TAYLOR_NORM = 1.0
_BLOCK = 6  # Paterson-Stockmeyer's block: the degree is summed as blocks of A^0..A^5 in A^6
# 1/k! for k = 0..23 laid out by block (row j: the coefficients of A^0..A^5 in block j); the
# terms past the degree are zero
_BLOCK_COEFFICIENTS = np.array(
    [
        [
            1.0 / math.factorial(j * _BLOCK + i) if j * _BLOCK + i <= _TAYLOR_DEGREE else 0.0
            for i in range(_BLOCK)
        ]
        for j in range(_TAYLOR_DEGREE // _BLOCK + 1)
    ]
)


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


def batch_dynamics(t: float, x: FloatArray, u: FloatArray, p: BatchParams) -> FloatArray:
    """Eq. (A.2) for each plant: dx/dt, shape (B, 6), for states x (B, 6) under voltages u (B,).

    The batched form of :func:`~dea_plant_sim.model.dea_dynamics` (same operations, same
    order), in m/s for z1..z4 and x, m/s^2 for x'.
    """
    del t  # time-invariant
    branches, pos, vel = x[:, :BRANCH_COUNT], x[:, POSITION_INDEX], x[:, VELOCITY_INDEX]
    out = np.empty_like(x)
    # eq. (15), second line: k_i z_i = eta_i (x' - z_i'); rows 1-4 of (A.2)
    out[:, :BRANCH_COUNT] = vel[:, None] - p.branch_stiffness / p.branch_damping * branches
    out[:, POSITION_INDEX] = vel
    # eq. (15) first line / sixth row of (A.2), with F from eq. (14) / (A.3)
    force = u * u * ((p.b * pos + p.c) * pos + p.d) + p.external_force
    k = p.branch_stiffness
    spring = ((k[:, 0] * branches[:, 0] + k[:, 1] * branches[:, 1]) + k[:, 2] * branches[:, 2]) + (
        k[:, 3] * branches[:, 3]
    )
    out[:, VELOCITY_INDEX] = (force - p.eta0 * vel - p.k * pos - spring) / p.mass
    return out


def constant_jacobian(p: BatchParams) -> FloatArray:
    """The entries of eq. (A.2)'s Jacobian that depend on neither state nor voltage, (B, 6, 6).

    Every entry but d(x'')/dx (:func:`batch_jacobian` adds it); a plant's own, computed once
    per batch rather than at every step.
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


def batch_jacobian(
    t: float, x: FloatArray, u: FloatArray, p: BatchParams, constant: FloatArray | None = None
) -> FloatArray:
    """Eq. (A.2)'s Jacobian d f / d x for each plant, shape (B, 6, 6).

    The batched form of :func:`~dea_plant_sim.model.dea_jacobian`; ``constant`` is
    :func:`constant_jacobian`'s (computed if None).
    """
    del t
    jac = (constant_jacobian(p) if constant is None else constant).copy()
    # row 6 of (A.2): dF/dx = U^2 (2 b x + c) from eq. (14), minus the spring k
    pos = x[:, POSITION_INDEX]
    jac[:, VELOCITY_INDEX, POSITION_INDEX] = (u * u * (2.0 * p.b * pos + p.c) - p.k) / p.mass
    return jac


def expm_batch(a: FloatArray) -> FloatArray:
    """The matrix exponential of each of a stack of square matrices, shape (B, n, n).

    Scaling and squaring with a Taylor series: each matrix is halved s times, s its own (from
    its 1-norm, so a matrix's result never depends on the others in the stack), until its
    1-norm is at most 1; the series of degree 18 is summed (Paterson-Stockmeyer), then squared
    s times. A matrix with a non-finite entry gives non-finite entries.
    """
    if a.ndim != 3 or a.shape[1] != a.shape[2]:
        msg = f"a must be a stack of square matrices (B, n, n), got shape {a.shape}"
        raise ValueError(msg)
    norm = np.abs(a).sum(axis=1).max(axis=1)  # 1-norm: the largest column sum
    with np.errstate(divide="ignore", invalid="ignore"):
        halvings = np.ceil(np.log2(norm / _TAYLOR_NORM))
    halvings = np.where(np.isfinite(halvings) & (halvings > 0), halvings, 0).astype(np.int64)
    scaled = a * np.ldexp(1.0, -halvings)[:, None, None]  # exact: a power of two
    # Paterson-Stockmeyer: the powers A^0..A^5 once, then Horner's rule in A^6 over blocks of
    # six terms (8 products instead of 18)
    size, n, _ = a.shape
    powers = np.empty((_BLOCK, size, n, n), dtype=np.float64)
    powers[0] = np.eye(n)
    powers[1] = scaled
    for i in range(2, _BLOCK):
        np.matmul(powers[i - 1], scaled, out=powers[i])
    top = powers[-1] @ scaled  # A^6
    # each block's combination of the powers, for every matrix at once (one small product)
    blocks = (_BLOCK_COEFFICIENTS @ powers.reshape(_BLOCK, -1)).reshape(-1, size, n, n)
    result = blocks[-1]
    for block in blocks[-2::-1]:
        result = block + top @ result
    most = int(halvings.max(initial=0))
    uniform = bool(np.all(halvings == most))  # the usual case (no selection needed)
    for squaring in range(most):
        squared = result @ result
        result = (
            squared if uniform else np.where((squaring < halvings)[:, None, None], squared, result)
        )
    return np.asarray(result, dtype=np.float64)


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


def exponential_euler_batch(
    x: FloatArray,
    u: FloatArray,
    dt: float | FloatArray,
    p: BatchParams,
    scales: FloatArray | None = None,
    constant: FloatArray | None = None,
) -> FloatArray:
    """One exponential Rosenbrock-Euler step of ``dt`` s (one for all, or (B,)) per plant.

    ``x1 = x0 + h phi1(h J) f0`` with the voltages u (B,) held over the step, as
    :meth:`~dea_plant_sim.integrator.ExponentialEulerStepper.step` with one sub-step; shape
    (B, 6). A plant with ``dt`` 0 stays where it is. ``scales`` are :func:`_velocity_scales`'s,
    ``constant`` :func:`constant_jacobian`'s (each computed if None).
    """
    size, n = x.shape
    s = _velocity_scales(p) if scales is None else scales
    h = np.broadcast_to(np.asarray(dt, dtype=np.float64), (size,))
    aug = np.zeros((size, n + 1, n + 1), dtype=np.float64)
    aug[:, :n, :n] = batch_jacobian(0.0, x, u, p, constant) * h[:, None, None]
    aug[:, :n, n] = batch_dynamics(0.0, x, u, p) * h[:, None]
    # velocity in units of s: D^-1 M D with D = diag(1, 1, 1, 1, 1, s, 1) (powers of two)
    aug[:, :, VELOCITY_INDEX] *= s[:, None]
    aug[:, VELOCITY_INDEX, :] /= s[:, None]
    increment = expm_batch(aug)[:, :n, n]
    increment[:, VELOCITY_INDEX] *= s
    return x + increment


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
        self._scales = _velocity_scales(self._params)
        self._constant = constant_jacobian(self._params)
        self.min_voltage = float(min_voltage)
        self.max_voltage = float(max_voltage)
        self._state: FloatArray = np.zeros((self._params.size, STATE_SIZE), dtype=np.float64)
        self._failed: BoolArray = np.zeros(self._params.size, dtype=bool)

    @property
    def size(self) -> int:
        """B, the number of plants."""
        return self._params.size

    @property
    def params(self) -> BatchParams:
        """The plants' SI parameters."""
        return self._params

    def step(self, voltage: ArrayLike, dt: ArrayLike) -> None:
        """Apply each plant's command (V: one for all, or (B,)) for ``dt`` s (one or (B,)).

        A plant given ``dt`` 0 stays where it is (a batch of runs of unequal lengths).
        """
        lengths = np.asarray(dt, dtype=np.float64)
        if not (np.all(np.isfinite(lengths)) and np.all(lengths >= 0.0) and np.any(lengths > 0)):
            msg = f"dt must be finite and >= 0, and not all 0, got {dt!r}"
            raise ValueError(msg)
        command = np.broadcast_to(np.asarray(voltage, dtype=np.float64), (self.size,))
        applied = np.clip(
            np.where(np.isfinite(command), command, 0.0), self.min_voltage, self.max_voltage
        )
        with np.errstate(over="ignore", invalid="ignore"):
            state = exponential_euler_batch(
                self._state, applied, lengths, self._params, self._scales, self._constant
            )
        self._failed |= ~np.isfinite(state).all(axis=1)
        state[self._failed] = np.nan
        self._state = state

    @property
    def state(self) -> FloatArray:
        """Copy of the states (B, 6), ``[z1, z2, z3, z4, x, x']`` each (m, m/s)."""
        return self._state.copy()

    @property
    def position(self) -> FloatArray:
        """True displacements x (B,) (m); NaN for a failed plant."""
        return self._state[:, POSITION_INDEX].copy()

    @property
    def failed(self) -> BoolArray:
        """Plants whose state became non-finite (B,)."""
        return self._failed.copy()


def simulate_open_loop_batch(
    voltages: ArrayLike,
    dt: float,
    params: Sequence[DeaModelParams] | BatchParams,
    *,
    min_voltage: float = 0.0,
    max_voltage: float = DEFAULT_MAX_VOLTAGE,
) -> FloatArray:
    """Drive fresh plants with voltages, one value per step; positions after each, (B, T) m.

    The batched :func:`~dea_plant_sim.plant.simulate_open_loop` (one sub-step). ``voltages`` is
    one sequence for every plant, shape (T,), or one per plant, (B, T). NaN marks a plant
    after it failed.
    """
    plant = BatchedDeaPlant(params, min_voltage=min_voltage, max_voltage=max_voltage)
    commands = np.asarray(voltages, dtype=np.float64)
    if commands.ndim == 1:
        commands = np.broadcast_to(commands, (plant.size, commands.shape[0]))
    if commands.ndim != 2 or commands.shape[0] != plant.size:
        msg = f"voltages must be (T,) or ({plant.size}, T), got shape {commands.shape}"
        raise ValueError(msg)
    positions = np.empty(commands.shape, dtype=np.float64)
    for i in range(commands.shape[1]):
        plant.step(commands[:, i], dt)
        positions[:, i] = plant.position
    return positions

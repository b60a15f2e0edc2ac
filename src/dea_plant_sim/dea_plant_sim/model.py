"""Lumped dynamic model of the planar DEA of Zou et al. (2022), section 3.2.

The actuator is a 1-DOF mass-spring-damper (mass ``m``, spring ``k``, air
damping ``eta0``) in parallel with four Maxwell (spring ``k_i`` in series with
dashpot ``eta_i``) rheological branches, driven by the electrostatic force of
eq. (14)::

    F(x, U) = U^2 (b x^2 + c x + d)                                   (14), (A.3)
    m x'' = -k x - sum_i k_i z_i + F(x, U) - eta0 x'                  (15)
    k_i z_i = eta_i (x' - z_i')                     i = 1..4          (15)

With the state of eq. (A.1), ``z = [z1, z2, z3, z4, x, x']``, this is the
first-order system of eq. (A.2), implemented by :func:`dea_dynamics`.

Units. Table 1 of the paper gives the identified numbers without stating the
units of every parameter. :class:`DeaModelParams` stores them exactly as
printed and reads them in the consistent system x [mm], U [kV], F [mN], m [g]
(so 1.3 g = 1.3e-3 kg; k, k_i in N/m = mN/mm; eta_i in N s/m = mN s/mm).
Everything the simulator integrates is SI (:class:`SiParams`, state in m and
m/s, voltage in V, force in N), obtained with :meth:`DeaModelParams.to_si`.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields
from typing import Final

import numpy as np
from numpy.typing import NDArray

from dea_interfaces.parameters import ANY, NON_NEGATIVE, POSITIVE, Range

FloatArray = NDArray[np.float64]

STATE_SIZE: Final[int] = 6
"""Length of the state vector of eq. (A.1)."""
POSITION_INDEX: Final[int] = 4
"""Index of the position x (m) in the state vector, z5 of eq. (A.1)."""
VELOCITY_INDEX: Final[int] = 5
"""Index of the velocity x' (m/s) in the state vector, z6 of eq. (A.1)."""
BRANCH_COUNT: Final[int] = 4
"""Number of Maxwell branches in eq. (15); their states are z1..z4 (m)."""

# Unit conversions from the paper's reading (x mm, U kV, F mN, m g) to SI.
_GRAMS_PER_KG: Final[float] = 1e3
# F[N] = 1e-3 F[mN] and U_kV = 1e-3 U_V, x_mm = 1e3 x_m, so
# F[N] = 1e-3 * (1e-3 U_V)^2 * (b (1e3 x)^2 + c (1e3 x) + d)
#      = U_V^2 * (1e-3 b x^2 + 1e-6 c x + 1e-9 d).
# (divisions by exact powers of ten keep e.g. 1.3 g -> 0.0013 kg correctly rounded)
_B_PAPER_PER_SI: Final[float] = 1e3
_C_PAPER_PER_SI: Final[float] = 1e6
_D_PAPER_PER_SI: Final[float] = 1e9

_POSITIVE_FIELDS: Final[frozenset[str]] = frozenset(
    {"m", "k", "k1", "k2", "k3", "k4", "eta1", "eta2", "eta3", "eta4"}
)
_NON_NEGATIVE_FIELDS: Final[frozenset[str]] = frozenset({"eta0"})
# the values each field's parameter (plant_sim's, the open loop's) allows
MODEL_RANGES: Final[dict[str, Range]] = {
    **dict.fromkeys(("b", "c", "d"), ANY),
    **dict.fromkeys(_POSITIVE_FIELDS, POSITIVE),
    **dict.fromkeys(_NON_NEGATIVE_FIELDS, NON_NEGATIVE),
}


@dataclass(frozen=True)
class SiParams:
    """Model parameters in SI units, as used by the integrator.

    Attributes:
        mass: Equivalent moving mass m (kg).
        k: Elastic membrane stiffness (N/m).
        eta0: Air-drag damping (N s/m).
        branch_stiffness: Maxwell branch stiffnesses k1..k4 (N/m).
        branch_damping: Maxwell branch dampings eta1..eta4 (N s/m).
        b: Quadratic force coefficient of eq. (14) (N/(V^2 m^2)).
        c: Linear force coefficient of eq. (14) (N/(V^2 m)).
        d: Constant force coefficient of eq. (14) (N/V^2).
        external_force: A force on the actuator from outside the model, e.g. a load or a
            push, added to eq. (15)'s actuation force (N, positive along +x; 0 in the paper).

    """

    mass: float
    k: float
    eta0: float
    branch_stiffness: tuple[float, float, float, float]
    branch_damping: tuple[float, float, float, float]
    b: float
    c: float
    d: float
    external_force: float = 0.0


@dataclass(frozen=True)
class DeaModelParams:
    """Identified parameters of Table 1, exactly as printed, in the paper's units.

    The units are the reading x [mm], U [kV], F [mN] (see the module docstring).
    Table 1 prints the fourth branch stiffness as "k_3"; it is k4 here.

    Attributes:
        m: Equivalent mass (g).
        k: Membrane stiffness (N/m == mN/mm).
        eta0: Air-drag damping (N s/m == mN s/mm).
        k1: Maxwell branch 1 stiffness (N/m).
        k2: Maxwell branch 2 stiffness (N/m).
        k3: Maxwell branch 3 stiffness (N/m).
        k4: Maxwell branch 4 stiffness (N/m); printed "k_3" in Table 1.
        eta1: Maxwell branch 1 damping (N s/m).
        eta2: Maxwell branch 2 damping (N s/m).
        eta3: Maxwell branch 3 damping (N s/m).
        eta4: Maxwell branch 4 damping (N s/m).
        b: Quadratic force coefficient of eq. (14) (mN/(kV^2 mm^2)).
        c: Linear force coefficient of eq. (14) (mN/(kV^2 mm)).
        d: Constant force coefficient of eq. (14) (mN/kV^2).

    """

    m: float = 1.3
    k: float = 32.196
    eta0: float = 0.136
    k1: float = 570.825
    k2: float = 129.208
    k3: float = 4.417
    k4: float = 0.162
    eta1: float = 0.077
    eta2: float = 0.225
    eta3: float = 3.448
    eta4: float = 17.101
    b: float = 0.0083
    c: float = 0.190
    d: float = 0.626

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Return the parameter names in declaration order."""
        return tuple(f.name for f in fields(cls))

    def validate(self) -> None:
        """Check that the parameters describe a physically meaningful plant.

        Raises:
            ValueError: If a field is not a finite real number, if any of m, k,
                k1..k4, eta1..eta4 is not strictly positive, or if eta0 is
                negative. The message names the offending field.

        """
        for name in self.field_names():
            raw = getattr(self, name)
            if isinstance(raw, bool) or not isinstance(raw, numbers.Real):
                msg = f"DeaModelParams.{name} must be a real number, got {raw!r}"
                raise ValueError(msg)
            value = float(raw)
            if not math.isfinite(value):
                msg = f"DeaModelParams.{name} must be finite, got {value!r}"
                raise ValueError(msg)
            if name in _POSITIVE_FIELDS and not value > 0.0:
                msg = f"DeaModelParams.{name} must be > 0, got {value!r}"
                raise ValueError(msg)
            if name in _NON_NEGATIVE_FIELDS and value < 0.0:
                msg = f"DeaModelParams.{name} must be >= 0, got {value!r}"
                raise ValueError(msg)

    def to_si(self) -> SiParams:
        """Validate and convert to SI units (kg, N/m, N s/m, N/V^2 ...).

        The conversion preserves eq. (14): for x in m and U in V,
        ``U^2 (b_si x^2 + c_si x + d_si)`` [N] equals
        ``1e-3 * U_kV^2 (b x_mm^2 + c x_mm + d)`` with x_mm = 1e3 x, U_kV = 1e-3 U.

        Raises:
            ValueError: If :meth:`validate` fails.

        """
        self.validate()
        return SiParams(
            mass=float(self.m) / _GRAMS_PER_KG,
            k=float(self.k),
            eta0=float(self.eta0),
            branch_stiffness=(
                float(self.k1),
                float(self.k2),
                float(self.k3),
                float(self.k4),
            ),
            branch_damping=(
                float(self.eta1),
                float(self.eta2),
                float(self.eta3),
                float(self.eta4),
            ),
            b=float(self.b) / _B_PAPER_PER_SI,
            c=float(self.c) / _C_PAPER_PER_SI,
            d=float(self.d) / _D_PAPER_PER_SI,
        )


def actuation_force(position: float, voltage: float, p: SiParams) -> float:
    """Electrostatic actuation force of eq. (14).

    Args:
        position: Actuator displacement x (m).
        voltage: Applied voltage U (V).
        p: SI model parameters.

    Returns:
        The force F(x, U) = U^2 (b x^2 + c x + d) (N).

    """
    # eq. (14) / (A.3), Horner form
    return voltage * voltage * ((p.b * position + p.c) * position + p.d)


def dea_dynamics(t: float, x: FloatArray, u: float, params: SiParams) -> FloatArray:
    """State derivative of eq. (A.2) (python-control ``updfcn`` signature).

    Args:
        t: Time (s); the model is time-invariant, so it is unused.
        x: State ``[z1, z2, z3, z4, x, x']`` of eq. (A.1) (m, m, m, m, m, m/s).
        u: Applied voltage U (V).
        params: SI model parameters.

    Returns:
        dx/dt, shape (6,) (m/s for z1..z4 and x, m/s^2 for x').

    """
    del t  # time-invariant
    z1, z2, z3, z4, pos, vel = x.tolist()
    k1, k2, k3, k4 = params.branch_stiffness
    e1, e2, e3, e4 = params.branch_damping
    # eq. (15), second line: k_i z_i = eta_i (x' - z_i'); rows 1-4 of (A.2)
    dz1 = vel - k1 / e1 * z1
    dz2 = vel - k2 / e2 * z2
    dz3 = vel - k3 / e3 * z3
    dz4 = vel - k4 / e4 * z4
    # eq. (15) first line / sixth row of (A.2), with F from eq. (14) / (A.3)
    force = u * u * ((params.b * pos + params.c) * pos + params.d) + params.external_force
    acc = (
        force - params.eta0 * vel - params.k * pos - (k1 * z1 + k2 * z2 + k3 * z3 + k4 * z4)
    ) / params.mass
    return np.array([dz1, dz2, dz3, dz4, vel, acc], dtype=np.float64)


def dea_jacobian(t: float, x: FloatArray, u: float, params: SiParams) -> FloatArray:
    """Analytic Jacobian d f / d x of eq. (A.2), shape (6, 6).

    Args:
        t: Time (s); unused.
        x: State of eq. (A.1) (SI).
        u: Applied voltage U (V).
        params: SI model parameters.

    Returns:
        The 6x6 Jacobian (units 1/s and the corresponding mixed units).

    """
    del t
    pos = float(x[POSITION_INDEX])
    m = params.mass
    jac = np.zeros((STATE_SIZE, STATE_SIZE), dtype=np.float64)
    for i, (k_i, eta_i) in enumerate(
        zip(params.branch_stiffness, params.branch_damping, strict=True)
    ):
        # rows 1-4 of (A.2): z_i' = z6 - (k_i / eta_i) z_i
        jac[i, i] = -k_i / eta_i
        jac[i, VELOCITY_INDEX] = 1.0
        # row 6 of (A.2): -(1/m) sum k_i z_i
        jac[VELOCITY_INDEX, i] = -k_i / m
    # row 5 of (A.2): z5' = z6
    jac[POSITION_INDEX, VELOCITY_INDEX] = 1.0
    # row 6 of (A.2): dF/dx = U^2 (2 b x + c) from eq. (14), minus the spring k
    jac[VELOCITY_INDEX, POSITION_INDEX] = (u * u * (2.0 * params.b * pos + params.c) - params.k) / m
    jac[VELOCITY_INDEX, VELOCITY_INDEX] = -params.eta0 / m
    return jac


def quasi_static_displacement(voltage: float, params: SiParams) -> float:
    """Steady-state displacement under a constant voltage (m).

    At rest every Maxwell branch of eq. (15) has relaxed (z_i = 0), so the
    equilibrium solves ``k x = U^2 (b x^2 + c x + d)``. The smallest
    non-negative root is returned; it is the stable equilibrium reached from
    rest when d > 0.

    Args:
        voltage: Constant voltage U (V).
        params: SI model parameters.

    Raises:
        ValueError: If the voltage is not finite, or there is no non-negative
            equilibrium (electromechanical pull-in).

    """
    if not math.isfinite(voltage):
        msg = f"voltage must be finite, got {voltage!r}"
        raise ValueError(msg)
    u2 = voltage * voltage
    # a2 x^2 + a1 x + a0 = 0, i.e. F(x, U) - k x = 0 with F from eq. (14)
    a2 = params.b * u2
    a1 = params.c * u2 - params.k
    a0 = params.d * u2
    if a0 == 0.0:
        return 0.0
    roots: list[float]
    if a2 == 0.0:
        roots = [] if a1 == 0.0 else [-a0 / a1]
    else:
        disc = a1 * a1 - 4.0 * a2 * a0
        if disc < 0.0:
            roots = []
        else:
            # numerically stable pair of roots (no cancellation)
            q = -0.5 * (a1 + math.copysign(math.sqrt(disc), a1))
            roots = [q / a2, a0 / q] if q != 0.0 else []
    candidates = [r for r in roots if r >= 0.0 and math.isfinite(r)]
    if not candidates:
        msg = (
            f"no non-negative equilibrium at {voltage!r} V: "
            "k x = U^2 (b x^2 + c x + d) has no root x >= 0 (pull-in)"
        )
        raise ValueError(msg)
    return min(candidates)


def quasi_static_voltage(position: float, params: SiParams) -> float:
    """Constant voltage that holds the actuator at rest at ``position`` (V).

    The inverse of :func:`quasi_static_displacement` on the stable branch,
    ``U = sqrt(k x / (b x^2 + c x + d))`` (relaxed branches, eq. (14), (15)).
    Beyond the fold of that curve (x = sqrt(d / b) for b, d > 0) the value is
    the voltage of an unstable equilibrium.

    Args:
        position: Displacement x (m); 0 V is returned for x <= 0.
        params: SI model parameters.

    Raises:
        ValueError: If the position is not finite or b x^2 + c x + d <= 0.

    """
    if not math.isfinite(position):
        msg = f"position must be finite, got {position!r}"
        raise ValueError(msg)
    if position <= 0.0:
        return 0.0
    denom = (params.b * position + params.c) * position + params.d
    if denom <= 0.0:
        msg = (
            f"b x^2 + c x + d = {denom!r} <= 0 at x = {position!r} m: "
            "no voltage produces a positive force there"
        )
        raise ValueError(msg)
    return math.sqrt(params.k * position / denom)

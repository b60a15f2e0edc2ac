"""Tests of the DEA model of eq. (14), (15), (A.1)-(A.3) and Table 1.

Run with ``PYTHONPATH=src/dea_plant_sim python -m pytest test/dea_plant_sim``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dea_plant_sim.model import (
    POSITION_INDEX,
    STATE_SIZE,
    VELOCITY_INDEX,
    DeaModelParams,
    SiParams,
    actuation_force,
    dea_dynamics,
    dea_jacobian,
    quasi_static_displacement,
    quasi_static_voltage,
)

# Table 1 of the paper, as printed (the 4th stiffness is printed "k_3").
TABLE_1 = {
    "m": 1.3,
    "k": 32.196,
    "eta0": 0.136,
    "k1": 570.825,
    "k2": 129.208,
    "k3": 4.417,
    "k4": 0.162,
    "eta1": 0.077,
    "eta2": 0.225,
    "eta3": 3.448,
    "eta4": 17.101,
    "b": 0.0083,
    "c": 0.190,
    "d": 0.626,
}
POSITIVE_FIELDS = ("m", "k", "k1", "k2", "k3", "k4", "eta1", "eta2", "eta3", "eta4")
SI = DeaModelParams().to_si()


def test_defaults_are_table_1_exactly_as_printed() -> None:
    """Every default equals the Table 1 number bit for bit, in declaration order."""
    params = DeaModelParams()
    assert DeaModelParams.field_names() == tuple(TABLE_1)
    for name, value in TABLE_1.items():
        assert getattr(params, name) == value, name


def test_params_are_frozen() -> None:
    """DeaModelParams is immutable, so a shared default instance is safe."""
    params = DeaModelParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.m = 2.0  # type: ignore[misc]


def test_to_si_mechanical_conversion() -> None:
    """Mass m in g becomes kg; k, k_i (N/m) and eta (N s/m) are already SI."""
    assert SI.mass == pytest.approx(1.3e-3, rel=1e-15)
    assert SI.k == 32.196
    assert SI.eta0 == 0.136
    assert SI.branch_stiffness == (570.825, 129.208, 4.417, 0.162)
    assert SI.branch_damping == (0.077, 0.225, 3.448, 17.101)
    assert SI.b == pytest.approx(0.0083e-3, rel=1e-15)
    assert SI.c == pytest.approx(0.190e-6, rel=1e-15)
    assert SI.d == pytest.approx(0.626e-9, rel=1e-15)


@pytest.mark.parametrize("x_mm", [-0.3, 0.0, 0.05, 0.2, 0.34, 5.0])
@pytest.mark.parametrize("u_kv", [0.0, 0.5, 1.0, 2.5, 4.0])
def test_to_si_force_equals_the_mm_kv_mn_reading(x_mm: float, u_kv: float) -> None:
    """F[N] from the SI params equals 1e-3 * U_kV^2 (b x_mm^2 + c x_mm + d) [mN]."""
    p = DeaModelParams()
    force_mn = u_kv**2 * (p.b * x_mm**2 + p.c * x_mm + p.d)  # eq. (14), paper units
    force_n = actuation_force(x_mm * 1e-3, u_kv * 1e3, SI)
    assert force_n == pytest.approx(1e-3 * force_mn, rel=1e-12, abs=1e-300)


def test_dynamics_equal_eq_15_evaluated_in_the_papers_units() -> None:
    """dea_dynamics (SI) equals eq. (15) written directly in mm, kV, mN, kg."""
    p = DeaModelParams()
    rng = np.random.default_rng(1)
    for _ in range(20):
        z_mm = rng.normal(0.0, 0.05, size=4)
        x_mm = float(rng.uniform(-0.1, 0.4))
        v_mm = float(rng.normal(0.0, 5.0))
        u_kv = float(rng.uniform(0.0, 4.0))
        ks = (p.k1, p.k2, p.k3, p.k4)
        etas = (p.eta1, p.eta2, p.eta3, p.eta4)
        # eq. (15): m x'' = -k x - sum k_i z_i + F(x, U) - eta0 x', m in kg
        force = u_kv**2 * (p.b * x_mm**2 + p.c * x_mm + p.d)
        acc_mm = (
            -p.k * x_mm
            - sum(k_i * z for k_i, z in zip(ks, z_mm, strict=True))
            + force
            - p.eta0 * v_mm
        ) / (p.m * 1e-3)
        # eq. (15): k_i z_i = eta_i (x' - z_i')
        dz_mm = [v_mm - k_i * z / eta for k_i, z, eta in zip(ks, z_mm, etas, strict=True)]
        state_si = np.array([*(z_mm * 1e-3), x_mm * 1e-3, v_mm * 1e-3])
        deriv = dea_dynamics(0.0, state_si, u_kv * 1e3, SI)
        assert deriv.shape == (STATE_SIZE,)
        np.testing.assert_allclose(deriv[:4], np.array(dz_mm) * 1e-3, rtol=1e-12)
        assert deriv[POSITION_INDEX] == pytest.approx(v_mm * 1e-3, rel=1e-15)
        assert deriv[VELOCITY_INDEX] == pytest.approx(acc_mm * 1e-3, rel=1e-10)


def test_defaults_validate() -> None:
    """Table 1 passes validation."""
    DeaModelParams().validate()


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("name", list(TABLE_1))
def test_validate_rejects_non_finite_field_naming_it(name: str, bad: float) -> None:
    """A NaN or infinite value in any field is rejected, and the message names it."""
    params = dataclasses.replace(DeaModelParams(), **{name: bad})
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        params.validate()
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        params.to_si()


@pytest.mark.parametrize("bad", [0.0, -1e-9, -5.0])
@pytest.mark.parametrize("name", POSITIVE_FIELDS)
def test_validate_rejects_non_positive_field_naming_it(name: str, bad: float) -> None:
    """m, k, k1..k4 and eta1..eta4 must be > 0; the message names the field."""
    params = dataclasses.replace(DeaModelParams(), **{name: bad})
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        params.validate()


def test_validate_eta0_may_be_zero_but_not_negative() -> None:
    """Air damping eta0 >= 0 is allowed; a negative value is rejected by name."""
    dataclasses.replace(DeaModelParams(), eta0=0.0).validate()
    with pytest.raises(ValueError, match=r"\beta0\b"):
        dataclasses.replace(DeaModelParams(), eta0=-0.1).validate()


def test_validate_accepts_any_finite_force_coefficients() -> None:
    """b, c, d of eq. (14) only have to be finite (their sign is not constrained)."""
    dataclasses.replace(DeaModelParams(), b=-1.0, c=0.0, d=-0.5).validate()


def test_validate_rejects_a_non_number_naming_it() -> None:
    """A string smuggled into a field is rejected with the field's name."""
    params = dataclasses.replace(DeaModelParams(), k="32.196")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"\bk\b"):
        params.validate()


@pytest.mark.parametrize(
    ("voltage_kv", "expected_mm"), [(1.0, 0.02), (2.0, 0.08), (3.0, 0.18), (4.0, 0.34)]
)
def test_quasi_static_stroke_matches_the_quoted_figures(
    voltage_kv: float, expected_mm: float
) -> None:
    """Static stroke is 0.02, 0.08, 0.18, 0.34 mm at 1..4 kV, to the quoted 0.01 mm.

    The figures are quoted to two decimals in mm, so the tolerance is rounding
    to two decimals (|error| <= 0.005 mm); the computed values are 0.0196,
    0.0797, 0.1849 and 0.3441 mm.
    """
    x = quasi_static_displacement(voltage_kv * 1e3, SI)
    assert round(x * 1e3, 2) == expected_mm


@pytest.mark.parametrize("voltage", [0.0, 500.0, 1000.0, 2500.0, 4000.0, 9000.0])
def test_quasi_static_displacement_is_a_rest_state_of_the_dynamics(
    voltage: float,
) -> None:
    """At x_qs with relaxed branches and zero velocity, eq. (A.2) gives dx/dt = 0."""
    x_qs = quasi_static_displacement(voltage, SI)
    state = np.zeros(STATE_SIZE)
    state[POSITION_INDEX] = x_qs
    deriv = dea_dynamics(0.0, state, voltage, SI)
    # the spring force k x_qs sets the force scale of the residual
    assert abs(deriv[VELOCITY_INDEX]) * SI.mass <= 1e-12 * max(SI.k * x_qs, 1e-30)
    np.testing.assert_array_equal(deriv[: POSITION_INDEX + 1], 0.0)


def test_quasi_static_displacement_is_the_smallest_non_negative_root() -> None:
    """Net force F - k x is positive on [0, x_qs) and zero at x_qs (stable branch)."""
    voltage = 4000.0
    x_qs = quasi_static_displacement(voltage, SI)
    grid = np.linspace(0.0, x_qs, 1001)[:-1]
    net = [actuation_force(float(x), voltage, SI) - SI.k * float(x) for x in grid]
    assert min(net) > 0.0


def test_quasi_static_zero_voltage_is_zero_displacement() -> None:
    """Without voltage the actuator rests at x = 0."""
    assert quasi_static_displacement(0.0, SI) == 0.0
    assert quasi_static_voltage(0.0, SI) == 0.0
    assert quasi_static_voltage(-1e-3, SI) == 0.0


def test_quasi_static_displacement_raises_beyond_pull_in() -> None:
    """Above the pull-in voltage (~9.8 kV for Table 1) there is no equilibrium."""
    quasi_static_displacement(9.8e3, SI)
    with pytest.raises(ValueError, match="pull-in"):
        quasi_static_displacement(9.9e3, SI)
    with pytest.raises(ValueError, match="finite"):
        quasi_static_displacement(math.nan, SI)


def test_quasi_static_displacement_linear_force_case() -> None:
    """With b = 0 the root is d U^2 / (k - c U^2), and none when c U^2 >= k."""
    linear = dataclasses.replace(SI, b=0.0)
    voltage = 3000.0
    expected = linear.d * voltage**2 / (linear.k - linear.c * voltage**2)
    assert quasi_static_displacement(voltage, linear) == pytest.approx(expected, 1e-14)
    with pytest.raises(ValueError, match="pull-in"):
        quasi_static_displacement(math.sqrt(linear.k / linear.c) * 1.01, linear)


def test_quasi_static_voltage_rejects_non_positive_denominator() -> None:
    """U = sqrt(k x / (b x^2 + c x + d)) is undefined when the bracket is <= 0."""
    params = dataclasses.replace(DeaModelParams(), b=0.0, c=0.0, d=-1.0).to_si()
    with pytest.raises(ValueError, match="<= 0"):
        quasi_static_voltage(1e-4, params)
    with pytest.raises(ValueError, match="finite"):
        quasi_static_voltage(math.inf, SI)


@settings(max_examples=200, deadline=None)
@given(st.floats(min_value=0.0, max_value=9.5e3))
def test_quasi_static_voltage_inverts_displacement(voltage: float) -> None:
    """quasi_static_voltage(quasi_static_displacement(U)) == U on the stable branch."""
    x = quasi_static_displacement(voltage, SI)
    assert quasi_static_voltage(x, SI) == pytest.approx(voltage, rel=1e-9, abs=1e-9)


@settings(max_examples=200, deadline=None)
@given(st.floats(min_value=0.0, max_value=5e-3))
def test_quasi_static_displacement_inverts_voltage(position: float) -> None:
    """quasi_static_displacement(quasi_static_voltage(x)) == x below the fold."""
    voltage = quasi_static_voltage(position, SI)
    assert quasi_static_displacement(voltage, SI) == pytest.approx(position, rel=1e-9, abs=1e-15)


def _finite_difference_jacobian(state: np.ndarray, voltage: float, params: SiParams) -> np.ndarray:
    jac = np.empty((STATE_SIZE, STATE_SIZE))
    for j in range(STATE_SIZE):
        step = 1e-6 * max(abs(float(state[j])), 1e-4)
        up = state.copy()
        down = state.copy()
        up[j] += step
        down[j] -= step
        jac[:, j] = (
            dea_dynamics(0.0, up, voltage, params) - dea_dynamics(0.0, down, voltage, params)
        ) / (2.0 * step)
    return jac


def test_jacobian_matches_finite_differences() -> None:
    """The analytic df/dx agrees with central differences of dea_dynamics."""
    rng = np.random.default_rng(7)
    for _ in range(25):
        state = np.concatenate(
            [
                rng.normal(0.0, 5e-5, size=4),  # z1..z4 (m)
                [rng.uniform(-1e-4, 4e-4)],  # x (m)
                [rng.normal(0.0, 5e-3)],  # x' (m/s)
            ]
        )
        voltage = float(rng.uniform(0.0, 4000.0))
        analytic = dea_jacobian(0.0, state, voltage, SI)
        numeric = _finite_difference_jacobian(state, voltage, SI)
        assert analytic.shape == (STATE_SIZE, STATE_SIZE)
        scale = np.abs(analytic).max()
        np.testing.assert_allclose(analytic, numeric, rtol=1e-6, atol=1e-9 * scale)


def test_jacobian_includes_the_electrostatic_softening() -> None:
    """d(x'')/dx = (U^2 (2 b x + c) - k) / m: the voltage softens the spring."""
    state = np.zeros(STATE_SIZE)
    state[POSITION_INDEX] = 3e-4
    j0 = dea_jacobian(0.0, state, 0.0, SI)[VELOCITY_INDEX, POSITION_INDEX]
    j4 = dea_jacobian(0.0, state, 4000.0, SI)[VELOCITY_INDEX, POSITION_INDEX]
    assert j0 == pytest.approx(-SI.k / SI.mass)
    assert j4 == pytest.approx((4000.0**2 * (2 * SI.b * 3e-4 + SI.c) - SI.k) / SI.mass, rel=1e-12)
    assert j0 < j4 < 0.0


def test_maxwell_time_constants_span_the_stiff_range() -> None:
    """eta_i / k_i are about 0.13 ms, 1.7 ms, 0.78 s and 106 s (why we need expm)."""
    taus = np.array(SI.branch_damping) / np.array(SI.branch_stiffness)
    np.testing.assert_allclose(taus, [1.349e-4, 1.741e-3, 0.7806, 105.56], rtol=1e-3)

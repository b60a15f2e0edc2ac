"""Tests of the exponential Rosenbrock-Euler stepper on the DEA model.

Run with ``PYTHONPATH=src/dea_plant_sim python -m pytest test/dea_plant_sim``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.integrate import solve_ivp  # type: ignore[import-untyped, unused-ignore]
from scipy.linalg import expm  # type: ignore[import-untyped, unused-ignore]

from dea_plant_sim.integrator import ExponentialEulerStepper
from dea_plant_sim.model import (
    POSITION_INDEX,
    STATE_SIZE,
    DeaModelParams,
    SiParams,
    dea_dynamics,
    dea_jacobian,
    quasi_static_displacement,
)
from dea_plant_sim.plant import simulate_open_loop

SI = DeaModelParams().to_si()
DT = 1e-3  # 1 kHz plant tick
# absolute tolerances for the reference: 1e-14 m on z_i and x, 1e-12 m/s on x'
REFERENCE_ATOL = np.array([1e-14, 1e-14, 1e-14, 1e-14, 1e-14, 1e-12])
REFERENCE_RTOL = 1e-10


def multisine_drive(times: NDArray[np.float64]) -> NDArray[np.float64]:
    """0-4 kV drive with equal raised-cosine components at 0.1, 0.5, 1 and 4 Hz (V).

    It starts at 0 V with zero slope and spans exactly 0..4 kV over 10 s.
    """
    freqs = (0.1, 0.5, 1.0, 4.0)
    mean_cos = sum(np.cos(2.0 * np.pi * f * times) for f in freqs) / len(freqs)
    return np.asarray(2000.0 * (1.0 - mean_cos), dtype=np.float64)


def reference_zoh_solution(
    voltages: NDArray[np.float64], dt: float, params: SiParams
) -> NDArray[np.float64]:
    """Positions after each tick from LSODA, integrated interval by interval.

    The input is constant on each interval, so each solve_ivp call sees a
    smooth right-hand side (no discontinuity for the error control to miss).
    """
    state = np.zeros(STATE_SIZE)
    positions = np.empty(voltages.shape[0])
    for i, voltage in enumerate(voltages.tolist()):
        sol = solve_ivp(
            dea_dynamics,
            (i * dt, (i + 1) * dt),
            state,
            method="LSODA",
            jac=dea_jacobian,
            args=(voltage, params),
            rtol=REFERENCE_RTOL,
            atol=REFERENCE_ATOL,
        )
        assert sol.success, sol.message
        state = sol.y[:, -1]
        positions[i] = state[POSITION_INDEX]
    return positions


def test_1khz_zoh_agrees_with_tight_lsoda_to_1e_7_of_the_stroke() -> None:
    """Plant at 1 kHz matches solve_ivp (rtol 1e-10) within 1e-7 of the stroke.

    The stepper's error here is 7.9e-9 of the stroke (printed with -s); the bound leaves a
    decade over it, and lies four decades below the sensor's resolution (one LSB, 0.3 % of
    Table 3's range).

    Drive: 10 s multisine covering 0.1, 0.5, 1 and 4 Hz over 0..4 kV, held
    constant over each 1 ms tick in both solutions. Error measure as eq. (17)
    of the paper: max |error| / (max - min of the reference).
    """
    times = DT * np.arange(10_000, dtype=np.float64)
    voltages = multisine_drive(times)
    assert voltages.min() >= 0.0
    assert voltages.max() <= 4000.0 + 1e-9
    simulated = simulate_open_loop(voltages, DT)
    reference = reference_zoh_solution(voltages, DT, SI)
    stroke = float(reference.max() - reference.min())
    max_error = float(np.abs(simulated - reference).max()) / stroke
    rms_error = float(np.sqrt(np.mean((simulated - reference) ** 2))) / stroke
    print(  # shown with pytest -s
        f"\nstroke {stroke * 1e3:.4f} mm, max error {max_error:.3e}, "
        f"rms error {rms_error:.3e} of the stroke"
    )
    assert stroke > 0.2e-3  # the drive really exercises the actuator (0.24 mm)
    assert max_error < 1e-7


def test_exact_for_linear_dynamics_with_held_input() -> None:
    """With b = 0 and a constant voltage the model is affine; the steps are exact.

    Closed form of x' = A x + g: x(T) = e^{AT} x0 + A^-1 (e^{AT} - I) g, here
    evaluated with an independent expm and linear solve at T = 1 s.
    """
    linear = dataclasses.replace(SI, b=0.0)
    voltage = 3500.0
    x0 = np.array([1e-5, -2e-5, 3e-5, 1e-6, 5e-5, 1e-3])
    a_mat = dea_jacobian(0.0, x0, voltage, linear)
    g_vec = dea_dynamics(0.0, np.zeros(STATE_SIZE), voltage, linear)
    steps = 1000
    horizon = steps * DT
    e_at = expm(a_mat * horizon)
    exact = e_at @ x0 + np.linalg.solve(a_mat, (e_at - np.eye(STATE_SIZE)) @ g_vec)
    stepper = ExponentialEulerStepper(dea_dynamics, dea_jacobian)
    state = x0
    for i in range(steps):
        state = stepper.step(i * DT, state, voltage, DT, linear)
    scale = np.abs(exact).max(initial=0.0)
    np.testing.assert_allclose(state, exact, rtol=0.0, atol=1e-10 * scale)
    # and one 1 s step is just as exact: no step-size limit from the 0.13 ms mode
    one_step = stepper.step(0.0, x0, voltage, horizon, linear)
    np.testing.assert_allclose(one_step, exact, rtol=0.0, atol=1e-10 * scale)


def test_long_steps_reach_the_quasi_static_rest_state() -> None:
    """Under 4 kV, 2500 steps of 1 s end at rest at x_qs with relaxed branches.

    The slowest mode decays at 0.0094 1/s, so after 2500 s it is down to
    e^-23.5 = 6e-11 of its initial size (about x_qs).
    """
    stepper = ExponentialEulerStepper(dea_dynamics, dea_jacobian)
    state = np.zeros(STATE_SIZE)
    for i in range(2500):
        state = stepper.step(float(i), state, 4000.0, 1.0, SI)
    x_qs = quasi_static_displacement(4000.0, SI)
    assert state[POSITION_INDEX] == pytest.approx(x_qs, rel=1e-9)
    np.testing.assert_allclose(state[:4], 0.0, atol=1e-9 * x_qs)


def _riccati(t: float, x: NDArray[np.float64], u: float, p: None) -> NDArray[np.float64]:
    del t, u, p
    return -(x**2)


def _riccati_jac(t: float, x: NDArray[np.float64], u: float, p: None) -> NDArray[np.float64]:
    del t, u, p
    return np.array([[-2.0 * x[0]]])


def test_second_order_convergence_on_a_nonlinear_scalar_ode() -> None:
    """On x' = -x^2, x(0) = 1 (x = 1/(1+t)) halving h cuts the error about 4x."""
    stepper = ExponentialEulerStepper(_riccati, _riccati_jac)
    errors = []
    for steps in (20, 40, 80):
        h = 1.0 / steps
        state = np.array([1.0])
        for i in range(steps):
            state = stepper.step(i * h, state, 0.0, h, None)
        errors.append(abs(float(state[0]) - 0.5))
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(3.5 < r < 4.5 for r in ratios), (errors, ratios)


def test_substeps_equal_repeated_short_steps() -> None:
    """substeps=4 over dt is the same as four steps of dt/4."""
    x0 = np.array([0.0, 0.0, 0.0, 0.0, 1e-4, 1e-2])
    sub = ExponentialEulerStepper(dea_dynamics, dea_jacobian, substeps=4)
    single = ExponentialEulerStepper(dea_dynamics, dea_jacobian)
    state = x0
    for i in range(4):
        state = single.step(i * DT / 4, state, 2500.0, DT / 4, SI)
    np.testing.assert_allclose(sub.step(0.0, x0, 2500.0, DT, SI), state, rtol=1e-13, atol=1e-18)
    assert sub.substeps == 4


def test_step_returns_a_new_array_and_leaves_the_input_alone() -> None:
    """step() must not modify the caller's state vector."""
    stepper = ExponentialEulerStepper(dea_dynamics, dea_jacobian)
    x0 = np.zeros(STATE_SIZE)
    x1 = stepper.step(0.0, x0, 4000.0, DT, SI)
    np.testing.assert_array_equal(x0, 0.0)
    assert x1[POSITION_INDEX] > 0.0


@pytest.mark.parametrize("dt", [0.0, -1e-3, math.nan, math.inf])
def test_step_rejects_non_positive_or_non_finite_dt(dt: float) -> None:
    """The step length dt must be finite and > 0."""
    stepper = ExponentialEulerStepper(dea_dynamics, dea_jacobian)
    with pytest.raises(ValueError, match="dt"):
        stepper.step(0.0, np.zeros(STATE_SIZE), 0.0, dt, SI)


def test_step_rejects_non_finite_input() -> None:
    """A NaN input would poison the state; the stepper refuses it."""
    stepper = ExponentialEulerStepper(dea_dynamics, dea_jacobian)
    with pytest.raises(ValueError, match="finite"):
        stepper.step(0.0, np.zeros(STATE_SIZE), math.nan, DT, SI)


@pytest.mark.parametrize("substeps", [0, -1, 1.5, True])
def test_constructor_rejects_bad_substeps(substeps: object) -> None:
    """The number of substeps must be an int >= 1."""
    with pytest.raises(ValueError, match="substeps"):
        ExponentialEulerStepper(dea_dynamics, dea_jacobian, substeps=substeps)  # type: ignore[arg-type]

"""The discrete PBSMC law (paper eqs. 1-13) against its set-valued definition and its claims."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dea_controller.controllers import PbsmcController, PbsmcGains

from .scenarios import (
    overshoot_percent,
    pbsmc_with_small_bound,
    pid_with_small_bound,
    step_response,
)


def backward_euler_solution(
    gains: PbsmcGains, sigma: float, a1: float, a2: float, t: float
) -> tuple[float, float]:
    """Solve f in F Sgn(s) with f = kd addot + kp adot + ki a directly, case by case.

    adot = (a - a1)/T, addot = (a - 2 a1 + a2)/T^2, s = sigma - adot - lambda addot. f grows and
    s falls with a, so exactly one of the three cases of Sgn holds: s = 0 with |f| <= F, or
    s > 0 with f = F, or s < 0 with f = -F. Each case is one linear equation in a.
    """
    h, kp, ki, kd, bound = gains.lambda_, gains.kp, gains.ki, gains.kd, gains.force_bound

    def force(a: float) -> float:
        return kd * (a - 2 * a1 + a2) / t**2 + kp * (a - a1) / t + ki * a

    def s(a: float) -> float:
        return sigma - (a - a1) / t - h * (a - 2 * a1 + a2) / t**2

    # each case solved with numpy, as a 1x1 linear system [coefficient] a = rhs
    coef_s = -(1 / t + h / t**2)
    a_on = float(np.linalg.solve([[coef_s]], [-(sigma + a1 / t - h * (-2 * a1 + a2) / t**2)])[0])
    coef_f = kd / t**2 + kp / t + ki
    base_f = kd * (-2 * a1 + a2) / t**2 - kp * a1 / t
    solutions = []
    if abs(force(a_on)) <= bound * (1 + 1e-12):
        solutions.append((force(a_on), a_on))
    for target in (bound, -bound):
        a_sat = float(np.linalg.solve([[coef_f]], [target - base_f])[0])
        if math.copysign(1.0, s(a_sat)) == math.copysign(1.0, target) and abs(s(a_sat)) > 0:
            solutions.append((target, a_sat))
    assert len(solutions) >= 1
    return solutions[0]


def log_uniform(rng: np.random.Generator, low: float, high: float) -> float:
    return float(10 ** rng.uniform(math.log10(low), math.log10(high)))


def test_each_step_is_the_backward_euler_solution_of_the_set_valued_law() -> None:
    """Over random gains, sample times and error histories, f_k and a_k solve eq. (11)."""
    rng = np.random.default_rng(20261213)
    checked = saturated = 0
    for _ in range(300):
        gains = PbsmcGains(
            lambda_=log_uniform(rng, 1e-4, 1e-1),
            force_bound=log_uniform(rng, 1e-3, 1.0),
            kp=log_uniform(rng, 1e-1, 1e3),
            ki=log_uniform(rng, 1e1, 1e6),
            kd=log_uniform(rng, 1e-4, 1.0),
        )
        controller = PbsmcController(gains)
        a1 = a2 = 0.0
        error_prev = None
        for _ in range(20):
            t = log_uniform(rng, 1e-5, 1e-2)
            reference = rng.normal(0.0, 1e-4)
            measurement = rng.normal(0.0, 1e-4)
            f = controller.step(reference, measurement, t)
            error = reference - measurement
            sigma = error + gains.lambda_ * (
                0.0 if error_prev is None else (error - error_prev) / t
            )
            f_direct, a_direct = backward_euler_solution(gains, sigma, a1, a2, t)
            scale = max(abs(a_direct), abs(a1), 1e-30)
            assert f == pytest.approx(f_direct, rel=1e-8, abs=1e-10 * gains.force_bound)
            assert controller.terms.proxy_integral == pytest.approx(
                a_direct, rel=1e-8, abs=1e-9 * scale
            )
            assert controller.terms.sliding_variable == pytest.approx(sigma, rel=1e-12, abs=1e-18)
            saturated += controller.terms.saturated
            checked += 1
            a2, a1 = a1, controller.terms.proxy_integral
            error_prev = error
    assert checked == 6000
    assert 0 < saturated < checked  # both branches of the law were exercised


finite = st.floats(min_value=-1.0, max_value=1.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(
    steps=st.lists(
        st.tuples(finite, finite, st.floats(min_value=1e-6, max_value=1.0)), min_size=1, max_size=40
    ),
    bound=st.floats(min_value=1e-6, max_value=10.0),
)
def test_output_never_exceeds_the_force_bound(
    steps: list[tuple[float, float, float]], bound: float
) -> None:
    """|f| <= F for any finite inputs, however large the error (eq. 13)."""
    controller = PbsmcController(
        PbsmcGains(lambda_=0.002, force_bound=bound, kp=65, ki=1e5, kd=0.7)
    )
    for reference, measurement, dt in steps:
        f = controller.step(reference, measurement, dt)
        assert math.isfinite(f)
        assert abs(f) <= bound


def test_unsaturated_proxy_stays_on_its_sliding_manifold() -> None:
    """While |f*| <= F, sigma_1 = sigma - adot - lambda addot = 0 (eqs. 2, 6), x_p = x + adot."""
    controller = PbsmcController(PbsmcGains(lambda_=0.002, force_bound=1.0, kp=65, ki=1e5, kd=0.7))
    a_prev = 0.0
    for k in range(200):
        measurement = 1e-6 * math.cos(k / 7)
        controller.step(1e-6 * math.sin(k / 10), measurement, 1e-3)
        terms = controller.terms
        assert not terms.saturated
        assert abs(terms.proxy_sliding_variable) <= 1e-12
        adot = (terms.proxy_integral - a_prev) / 1e-3
        assert terms.proxy_position == pytest.approx(measurement + adot, rel=1e-9, abs=1e-15)
        a_prev = terms.proxy_integral


def test_recovers_from_long_saturation_with_less_overshoot_than_a_saturated_pid() -> None:
    """The "safer PID" of Kikuuwe et al.: same gains, same output bound, a long saturation."""
    pbsmc = step_response(pbsmc_with_small_bound())
    pid = step_response(pid_with_small_bound(anti_windup=False))
    saturated_seconds = np.count_nonzero(pbsmc.saturated) * 1e-3
    assert saturated_seconds > 0.5  # the scenario does saturate for long
    assert overshoot_percent(pbsmc) < 0.5 * overshoot_percent(pid)
    assert overshoot_percent(pbsmc) < 2.0


@pytest.mark.parametrize("name", ["lambda_", "force_bound", "kp", "ki", "kd"])
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_gains_outside_the_stability_condition_are_refused_by_name(name: str, bad: float) -> None:
    """Appendix A: lambda, F, kp, ki, kd must all be positive; the error names the gain."""
    gains = {"lambda_": 0.002, "force_bound": 0.009, "kp": 65.0, "ki": 1e5, "kd": 0.7}
    gains[name] = bad
    with pytest.raises(ValueError, match=name):
        PbsmcGains(**gains)


def test_reset_forgets_the_proxy() -> None:
    """After reset() the controller answers exactly like a new one."""
    gains = PbsmcGains(lambda_=0.002, force_bound=0.009, kp=65.0, ki=1e5, kd=0.7)
    used, fresh = PbsmcController(gains), PbsmcController(gains)
    for k in range(50):
        used.step(1e-4, 1e-5 * k, 1e-3)
    used.reset()
    assert [used.step(1e-4, 0.0, 1e-3) for _ in range(5)] == [
        fresh.step(1e-4, 0.0, 1e-3) for _ in range(5)
    ]


def test_non_finite_inputs_are_refused() -> None:
    """step() refuses NaN/inf: a node must filter them (and does, see the node tests)."""
    controller = PbsmcController(PbsmcGains(0.002, 0.009, 65.0, 1e5, 0.7))
    for args in ((math.nan, 0.0, 1e-3), (0.0, math.inf, 1e-3), (0.0, 0.0, 0.0)):
        with pytest.raises(ValueError, match="must be"):
            controller.step(*args)

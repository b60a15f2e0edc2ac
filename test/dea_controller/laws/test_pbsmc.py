"""The discrete PBSMC law (paper eqs. 1-13) against its set-valued definition and its claims."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dea_controller.laws import PbsmcController, PbsmcGains

from .scenarios import (
    overshoot_percent,
    pbsmc_with_small_bound,
    pid_with_small_bound,
    step_response,
)


def backward_euler_solution(
    gains: PbsmcGains,
    sigma: float,
    history: tuple[float, float, float],
    t: float,
    lower: float,
) -> tuple[float, float]:
    """Solve f in Sgn_[lower, F](s) with f = kd addot + kp adot + ki a directly, case by case.

    ``history`` is (a_{k-1}, a_{k-2}, T_{k-1}). Backward Euler on the measured steps:
    adot = (a - a_{k-1})/T, addot = (adot - (a_{k-1} - a_{k-2})/T_{k-1})/T, and
    s = sigma - adot - lambda addot (eq. 6). f is affine and rising in a, s affine and falling,
    so exactly one case of the set-valued law holds: s = 0 with lower <= f <= F, or s > 0 with
    f = F, or s < 0 with f = lower. Each case is one linear equation in a, solved with numpy.
    """
    h, kp, ki, kd, bound = gains.lambda_, gains.kp, gains.ki, gains.kd, gains.force_bound
    a1, a2, t_prev = history
    v1 = (a1 - a2) / t_prev

    def force(a: float) -> float:
        adot = (a - a1) / t
        return kd * (adot - v1) / t + kp * adot + ki * a

    def s(a: float) -> float:
        adot = (a - a1) / t
        return sigma - adot - h * (adot - v1) / t

    def root(g: Callable[[float], float], target: float) -> float:
        # g is affine in a: g(a) = g(0) + slope a; solve slope a = target - g(0)
        slope = g(1.0) - g(0.0)
        return float(np.linalg.solve([[slope]], [target - g(0.0)])[0])

    solutions = []
    a_on = root(s, 0.0)
    if lower - 1e-12 * bound <= force(a_on) <= bound * (1 + 1e-12):
        solutions.append((force(a_on), a_on))
    for target, sign in ((bound, 1.0), (lower, -1.0)):
        a_sat = root(force, target)
        if s(a_sat) * sign > 0:
            solutions.append((target, a_sat))
    assert len(solutions) >= 1
    return solutions[0]


def log_uniform(rng: np.random.Generator, low: float, high: float) -> float:
    return float(10 ** rng.uniform(math.log10(low), math.log10(high)))


def test_each_step_is_the_backward_euler_solution_of_the_set_valued_law() -> None:
    """Over random gains, bounds, varying steps and error histories, f_k and a_k solve eq. (11)."""
    rng = np.random.default_rng(20261213)
    checked = saturated = 0
    for trial in range(300):
        gains = PbsmcGains(
            lambda_=log_uniform(rng, 1e-4, 1e-1),
            force_bound=log_uniform(rng, 1e-3, 1.0),
            kp=log_uniform(rng, 1e-1, 1e3),
            ki=log_uniform(rng, 1e1, 1e6),
            kd=log_uniform(rng, 1e-4, 1.0),
        )
        # half the trials: the paper's symmetric [-F, F]; half: a raised lower bound
        lower = -gains.force_bound if trial % 2 else rng.uniform(-1, 0.9) * gains.force_bound
        controller = PbsmcController(gains, lower_bound=lower)
        a1 = a2 = 0.0
        t_prev = 1.0  # any: a_{k-1} = a_{k-2} = 0 before the first step
        error_prev = None
        for _ in range(20):
            t = log_uniform(rng, 1e-5, 1e-2)
            reference = rng.normal(0.0, 1e-4)
            measurement = rng.normal(0.0, 1e-4)
            f = controller.step(reference, measurement, t)
            error = reference - measurement
            rate = 0.0 if error_prev is None else (error - error_prev) / t
            sigma = error + gains.lambda_ * rate
            f_direct, a_direct = backward_euler_solution(gains, sigma, (a1, a2, t_prev), t, lower)
            scale = max(abs(a_direct), abs(a1), 1e-30)
            assert f == pytest.approx(f_direct, rel=1e-8, abs=1e-10 * gains.force_bound)
            assert controller.terms.proxy_integral == pytest.approx(
                a_direct, rel=1e-8, abs=1e-9 * scale
            )
            assert controller.terms.sliding_variable == pytest.approx(sigma, rel=1e-12, abs=1e-18)
            saturated += controller.terms.saturated
            checked += 1
            a2, a1, t_prev = a1, controller.terms.proxy_integral, t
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
    """|f| <= F for any finite inputs, however large the error (eq. 13); f >= a raised floor."""
    gains = PbsmcGains(lambda_=0.002, force_bound=bound, kp=65, ki=1e5, kd=0.7)
    symmetric, one_sided = PbsmcController(gains), PbsmcController(gains, lower_bound=0.0)
    for reference, measurement, dt in steps:
        f = symmetric.step(reference, measurement, dt)
        assert math.isfinite(f)
        assert abs(f) <= bound
        f = one_sided.step(reference, measurement, dt)
        assert 0.0 <= f <= bound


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


def test_constant_step_reduces_to_kikuuwes_closed_form() -> None:
    """With a constant T the law is the second-difference closed form of Kikuuwe et al.:
    f* = (kd + kp T + ki T^2)/(H + T) Sigma + ki a1 + (kp H + ki T H - kd)/(H T + T^2) da."""
    g = PbsmcGains(lambda_=0.002, force_bound=0.009, kp=65.0, ki=1e5, kd=0.7)
    controller = PbsmcController(g)
    t, h = 1e-3, g.lambda_
    a1 = a2 = 0.0
    error_prev = None
    rng = np.random.default_rng(3)
    for _ in range(500):
        reference, measurement = rng.normal(1e-4, 2e-5), rng.normal(1e-4, 2e-5)
        f = controller.step(reference, measurement, t)
        error = reference - measurement
        sigma = error + h * (0.0 if error_prev is None else (error - error_prev) / t)
        da = a1 - a2
        stiffness = g.kd + g.kp * t + g.ki * t * t
        f_star = (
            stiffness / (h + t) * sigma
            + g.ki * a1
            + (g.kp * h + g.ki * t * h - g.kd) / (h * t + t * t) * da
        )
        f_kikuuwe = min(max(f_star, -g.force_bound), g.force_bound)
        a = ((g.kd + g.kp * t) * a1 + g.kd * da + t * t * f_kikuuwe) / stiffness
        assert f == pytest.approx(f_kikuuwe, rel=1e-9, abs=1e-15)
        assert controller.terms.proxy_integral == pytest.approx(a, rel=1e-9, abs=1e-18)
        a2, a1, error_prev = a1, a, error


def test_a_lower_bound_outside_the_force_bound_is_refused_and_changes_nothing() -> None:
    gains = PbsmcGains(lambda_=0.002, force_bound=0.009, kp=65.0, ki=1e5, kd=0.7)
    with pytest.raises(ValueError, match="lowest output"):
        PbsmcController(gains, lower_bound=0.009)
    controller = PbsmcController(gains, lower_bound=0.0)
    smaller = PbsmcGains(lambda_=0.002, force_bound=0.001, kp=65.0, ki=1e5, kd=0.7)
    with pytest.raises(ValueError, match="lowest output"):
        controller.set_gains(smaller, lower_bound=0.002)
    assert controller.gains == gains
    assert controller.lower_bound == 0.0

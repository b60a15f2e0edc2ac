"""The PID baseline: its terms, its limits and its anti-windup."""

from __future__ import annotations

import math

import pytest

from dea_controller.laws import PidController, PidGains
from dea_controller.laws.pid import OutputLimits

from .scenarios import overshoot_percent, pid_with_small_bound, step_response


def test_terms_are_kp_e_plus_ki_integral_plus_kd_rate() -> None:
    """Unsaturated, u = kp e + ki sum(e dt) + kd (e_k - e_k-1)/dt, term by term."""
    pid = PidController(PidGains(kp=2.0, ki=3.0, kd=0.5), OutputLimits(-100.0, 100.0))
    errors = [0.1, 0.3, -0.2, 0.05]
    integral = 0.0
    for k, e in enumerate(errors):
        u = pid.step(e, 0.0, 0.01)
        integral += 3.0 * e * 0.01
        rate = 0.0 if k == 0 else (e - errors[k - 1]) / 0.01
        assert pid.terms.p_term == pytest.approx(2.0 * e)
        assert pid.terms.i_term == pytest.approx(integral)
        assert pid.terms.d_term == pytest.approx(0.5 * rate)
        assert u == pytest.approx(2.0 * e + integral + 0.5 * rate)


def test_output_is_clamped_to_the_limits_and_flagged() -> None:
    """A huge error gives exactly the upper limit, a huge negative one the lower."""
    pid = PidController(PidGains(kp=1e6, ki=0.0, kd=0.0), OutputLimits(0.0, 0.01))
    assert pid.step(1.0, 0.0, 1e-3) == 0.01
    assert pid.terms.saturated
    assert pid.step(-1.0, 0.0, 1e-3) == 0.0
    assert pid.terms.saturated


def test_anti_windup_holds_the_integrator_while_saturated() -> None:
    """While the output sits at the upper limit with a positive error, the I term stops."""
    pid = PidController(PidGains(kp=0.0, ki=10.0, kd=0.0), OutputLimits(-1.0, 1.0))
    for _ in range(1000):
        pid.step(1.0, 0.0, 0.01)
    assert pid.terms.i_term == pytest.approx(1.0)  # stopped at the limit, not 100
    plain = PidController(
        PidGains(kp=0.0, ki=10.0, kd=0.0), OutputLimits(-1.0, 1.0), anti_windup=False
    )
    for _ in range(1000):
        plain.step(1.0, 0.0, 0.01)
    assert plain.terms.i_term == pytest.approx(100.0)


def test_anti_windup_does_not_integrate_while_the_p_term_saturates_the_output() -> None:
    """Conditional integration: with the output held at its limit by kp e alone, the I term
    stays where it was (clamping the I term to the limits alone would let it grow to 1)."""
    pid = PidController(PidGains(kp=10.0, ki=10.0, kd=0.0), OutputLimits(-1.0, 1.0))
    for _ in range(100):
        assert pid.step(1.0, 0.0, 0.01) == 1.0
    assert pid.terms.i_term == 0.0


def test_anti_windup_cuts_the_overshoot_after_a_long_saturation() -> None:
    """On the DEA plant, a large step with a small bound: overshoot with and without."""
    with_aw = overshoot_percent(step_response(pid_with_small_bound(anti_windup=True)))
    without = overshoot_percent(step_response(pid_with_small_bound(anti_windup=False)))
    assert with_aw < 0.5 * without


def test_derivative_filter_smooths_a_step_in_the_error() -> None:
    """With a time constant tau, the D term of a unit error step rises as 1 - exp(-dt/tau)."""
    raw = PidController(PidGains(0.0, 0.0, 1.0), OutputLimits(-1e9, 1e9))
    filtered = PidController(
        PidGains(0.0, 0.0, 1.0), OutputLimits(-1e9, 1e9), derivative_time_constant=0.01
    )
    for pid in (raw, filtered):
        pid.step(0.0, 0.0, 1e-3)
        pid.step(1.0, 0.0, 1e-3)
    assert raw.terms.d_term == pytest.approx(1000.0)
    assert filtered.terms.d_term == pytest.approx(1000.0 * (1 - math.exp(-0.1)))


@pytest.mark.parametrize("bad", [-1.0, math.nan, math.inf])
def test_negative_or_non_finite_gains_are_refused(bad: float) -> None:
    """Each gain must be finite and >= 0; the message names it."""
    for name in ("kp", "ki", "kd"):
        gains = {"kp": 1.0, "ki": 1.0, "kd": 1.0, name: bad}
        with pytest.raises(ValueError, match=name):
            PidGains(**gains)


def test_empty_output_interval_is_refused() -> None:
    """lower < upper, both finite."""
    with pytest.raises(ValueError, match="lower < upper"):
        OutputLimits(1.0, 1.0)
    with pytest.raises(ValueError, match="finite"):
        OutputLimits(0.0, math.inf)

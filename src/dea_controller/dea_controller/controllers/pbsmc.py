"""Proxy-based sliding-mode control (PBSMC), paper eqs. (1)-(13), in discrete time.

The proxy is a massless object (eq. 10) pulled along the sliding manifold by a bounded
sliding-mode force (eq. 1) and coupled to the actuator by a PID (eq. 3). With
a = integral of (x_p - x) (eq. 4) and sigma the sliding variable of the actuator (eq. 5), the law
is the set-valued algebraic equation (eq. 11)

    f = kp adot + ki a + kd addot  in  F Sgn(sigma - adot - lambda addot).

It is discretised with backward Euler (Kikuuwe et al. 2010, the paper's ref. [29]):
adot_k = (a_k - a_{k-1}) / T, addot_k = (a_k - 2 a_{k-1} + a_{k-2}) / T^2. The inclusion then has a
unique solution in closed form, which is eq. (13) in discrete time: the unsaturated force f* of
the proxy sitting on the manifold, clamped to [-F, F], and a_k from f_k.

Units (SI, the project's convention): positions m, time s, force N. Gains: lambda_ s,
force_bound N, kp N/m, ki N/(m s), kd N s/m.
"""

from __future__ import annotations

from dataclasses import dataclass

from dea_controller.controllers.base import ControllerTerms, check_step_inputs, require_positive

_STABILITY = " (the stability condition of the paper's Appendix A: all gains positive)"


@dataclass(frozen=True)
class PbsmcGains:
    """PBSMC gains; all must be positive (Appendix A, eqs. A.22 and A.27)."""

    lambda_: float  # s, time constant of the sliding manifold (H in Kikuuwe et al.)
    force_bound: float  # N, F: the bound of the sliding-mode force, so |f| <= F
    kp: float  # N/m
    ki: float  # N/(m s)
    kd: float  # N s/m

    def __post_init__(self) -> None:
        """Refuse gains outside the stability condition, naming the offending gain."""
        for name in ("lambda_", "force_bound", "kp", "ki", "kd"):
            require_positive(name, float(getattr(self, name)), _STABILITY)


# Tuned on the simulated plant (Table 1) for the reference generator's default sine (0.1 mm
# amplitude about 0.15 mm) with bench/tune_gains.py, then rounded; see the README.
DEFAULT_PBSMC_GAINS = PbsmcGains(lambda_=0.002, force_bound=0.009, kp=65.0, ki=1.0e5, kd=0.7)


class PbsmcController:
    """Discrete-time PBSMC with the :class:`~.base.Controller` interface."""

    kind = "pbsmc"

    def __init__(self, gains: PbsmcGains) -> None:
        """Start at rest with ``gains``."""
        self._gains = gains
        self.reset()

    @property
    def gains(self) -> PbsmcGains:
        """The gains in use."""
        return self._gains

    @gains.setter
    def gains(self, gains: PbsmcGains) -> None:
        """Change gains between steps, keeping the proxy's state (bumpless for small changes)."""
        self._gains = gains

    def reset(self) -> None:
        """Put the proxy on the actuator: a_{k-1} = a_{k-2} = 0 and no error history."""
        self._a1 = 0.0  # a_{k-1}, m s
        self._a2 = 0.0  # a_{k-2}, m s
        self._error_prev: float | None = None  # e_{k-1} = x_d - x, m
        self._terms = ControllerTerms()

    @property
    def terms(self) -> ControllerTerms:
        """The proxy's state and sliding variables at the last step."""
        return self._terms

    def step(self, reference: float, measurement: float, dt: float) -> float:
        """Solve the discrete inclusion for this sample; return f in [-F, F], N."""
        check_step_inputs(reference, measurement, dt)
        g = self._gains
        h, t = g.lambda_, dt
        error = reference - measurement
        # eq. (5) with the backward difference of the error; zero rate on the first sample.
        error_rate = 0.0 if self._error_prev is None else (error - self._error_prev) / t
        sigma = error + h * error_rate

        a1, a2 = self._a1, self._a2
        da = a1 - a2
        stiffness = g.kd + g.kp * t + g.ki * t * t
        # f*: the force that keeps the proxy on its manifold (sigma_1 = 0, eq. 2).
        f_star = (
            stiffness / (h + t) * sigma
            + g.ki * a1
            + (g.kp * h + g.ki * t * h - g.kd) / (h * t + t * t) * da
        )
        f = min(max(f_star, -g.force_bound), g.force_bound)  # eq. (13): F sat(f*/F)
        # a_k from f_k = kd addot_k + kp adot_k + ki a_k (eq. 8) under backward Euler.
        a = ((g.kd + g.kp * t) * a1 + g.kd * da + t * t * f) / stiffness

        adot = (a - a1) / t  # = x_p - x
        addot = ((a - a1) - da) / (t * t)
        self._terms = ControllerTerms(
            saturated=abs(f_star) > g.force_bound,
            proxy_position=measurement + adot,
            proxy_integral=a,
            sliding_variable=sigma,
            proxy_sliding_variable=sigma - adot - h * addot,  # eq. (6)
            unsaturated_output=f_star,
        )
        self._a2, self._a1 = a1, a
        self._error_prev = error
        return f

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

A DEA cannot pull (its force goes as U^2), so an actuator may deliver less than -F. The lower
bound of the set-valued law can therefore be raised (``lower_bound``, e.g. 0 N): f then lies in
[lower_bound, F], F Sgn becomes the corresponding one-sided set, and the proxy never assumes a
force the actuator did not apply. The derivation, and so the closed form, is unchanged: f* is
clamped to the interval. The default is the paper's symmetric [-F, F].

The update is written once (:func:`pbsmc_update`), for one loop (floats, what a node runs:
:class:`PbsmcController`) and for a batch of loops with gains of their own (arrays, what the
offline work runs: :class:`PbsmcBatch`).

Units (SI, the project's convention): positions m, time s, force N. Gains: lambda_ s,
force_bound N, kp N/m, ki N/(m s), kd N s/m.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Generic, NamedTuple

import numpy as np

from dea_controller.laws.base import CheckedController, ControllerTerms, require_positive
from dea_controller.laws.batch import BatchController, State
from dea_controller.laws.catalogue import PBSMC
from dea_controller.laws.elementwise import FloatArray, Value, clamp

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


# From dea_controller.experiments.tuning (`tune_gains pbsmc`, docs/tuning.md): the worst case over
# lockstep and the two measured wall-clock latency profiles on the training sines, scored on
# held-out cases and on latency draws the search never saw. F is the force the amplifier
# delivers at 4 kV under the default voltage map (6.26e-10 N/V^2 x (4000 V)^2 = 0.010016 N):
# below it the bound binds before the amplifier does (on the perturbed plant e_m 19.7 % against
# 7.2 % with F at the amplifier's force).
DEFAULT_PBSMC_GAINS = PbsmcGains(
    lambda_=3.54e-3, force_bound=0.010016, kp=43.6, ki=1.75e4, kd=0.175
)


class PbsmcState(NamedTuple, Generic[Value]):
    """What the law keeps from one sample to the next."""

    integral: Value  # a_k, eq. (4), m s
    rate: Value  # adot_k = x_p - x at the sample, m
    error: Value  # e_k = x_d - x, m


class PbsmcUpdate(NamedTuple, Generic[Value]):
    """One sample's solution of the discrete inclusion."""

    output: Value  # f_k in [lower, F], N
    unsaturated: Value  # f*, the force of the proxy on its manifold, N
    sigma: Value  # eq. (5), m
    proxy_sigma: Value  # sigma_1, eq. (6), m
    state: PbsmcState[Value]


def pbsmc_update(
    gains: tuple[Value, Value, Value, Value, Value],
    lower: Value,
    previous: PbsmcState[Value],
    error: Value,
    t: Value,
) -> PbsmcUpdate[Value]:
    """Solve the discrete inclusion (eq. 11) for one sample, given the last one's state.

    ``gains`` is (lambda_, force_bound, kp, ki, kd); ``lower`` the lowest output (N); ``error``
    e_k = x_d - x (m); ``t`` the measured time since the last sample (s). Pass the error itself
    as ``previous.error`` on a law's first step (its rate is then 0).
    """
    h, upper, kp, ki, kd = gains
    # eq. (5) with the backward difference of the error
    sigma = error + h * ((error - previous.error) / t)
    # Backward Euler with the measured step T: adot_k = (a_k - a_{k-1}) / T and
    # addot_k = (adot_k - adot_{k-1}) / T, adot_{k-1} kept from the previous step (for a
    # constant T this is Kikuuwe's second difference of a; with a varying T it stays
    # consistent). Solve in u = adot_k: f(u) = kd (u - v1)/T + kp u + ki (a1 + T u) rises
    # with u, s(u) = sigma - u - lambda (u - v1)/T falls, so exactly one case of Sgn holds.
    a1, v1 = previous.integral, previous.rate
    stiffness = kd / t + kp + ki * t  # df/du, N s/m
    offset = ki * a1 - kd * v1 / t  # f(0), N
    u_on_manifold = (t * sigma + h * v1) / (t + h)  # s(u) = 0: sigma_1 = 0, eq. (2)
    f_star = stiffness * u_on_manifold + offset  # eq. (11) with the proxy on its manifold
    f = clamp(f_star, lower, upper)  # eq. (13): F sat(f*/F), one-sided if raised
    u = (f - offset) / stiffness  # f_k = kd addot_k + kp adot_k + ki a_k, eq. (8)
    return PbsmcUpdate(
        output=f,
        unsaturated=f_star,
        sigma=sigma,
        proxy_sigma=sigma - u - h * ((u - v1) / t),
        state=PbsmcState(a1 + t * u, u, error),
    )


class PbsmcController(CheckedController):
    """Discrete-time PBSMC with the :class:`~.base.Controller` interface."""

    kind = PBSMC

    def __init__(self, gains: PbsmcGains, *, lower_bound: float | None = None) -> None:
        """Start at rest with ``gains``; ``lower_bound`` (N, in [-F, F)) defaults to -F."""
        self.set_gains(gains, lower_bound=lower_bound)
        self.reset()

    @property
    def gains(self) -> PbsmcGains:
        """The gains in use."""
        return self._gains

    @property
    def lower_bound(self) -> float:
        """The lowest output, N: -F (the paper's law) unless raised."""
        return self._lower

    def set_gains(self, gains: PbsmcGains, *, lower_bound: float | None = None) -> None:
        """Change gains (and the lower bound) between steps, keeping the proxy's state.

        All or nothing: a lower bound outside [-F, F) raises ValueError and changes nothing.
        """
        lower = -gains.force_bound if lower_bound is None else lower_bound
        if not (math.isfinite(lower) and -gains.force_bound <= lower < gains.force_bound):
            msg = (
                f"the lowest output must be in [-force_bound, force_bound) = "
                f"[{-gains.force_bound}, {gains.force_bound}) N, got {lower} N"
            )
            raise ValueError(msg)
        self._gains = gains
        self._lower = lower

    def reset(self) -> None:
        """Put the proxy on the actuator: a = adot = 0 and no error history."""
        self._a1 = 0.0  # a_{k-1}, m s
        self._adot1 = 0.0  # adot_{k-1} = x_p - x at the previous sample, m
        self._error_prev: float | None = None  # e_{k-1} = x_d - x, m
        self._terms = ControllerTerms()

    def _step(self, reference: float, measurement: float, dt: float) -> float:
        """Solve the discrete inclusion for this sample; return f in [lower_bound, F], N.

        The terms: the proxy's state and sliding variables.
        """
        g = self._gains
        error = reference - measurement
        previous = PbsmcState(
            self._a1, self._adot1, error if self._error_prev is None else self._error_prev
        )
        update = pbsmc_update(
            (g.lambda_, g.force_bound, g.kp, g.ki, g.kd), self._lower, previous, error, dt
        )
        state = update.state
        self._terms = ControllerTerms(
            saturated=update.output != update.unsaturated,
            proxy_position=measurement + state.rate,  # adot = x_p - x
            proxy_integral=state.integral,
            sliding_variable=update.sigma,
            proxy_sliding_variable=update.proxy_sigma,
            unsaturated_output=update.unsaturated,
        )
        self._a1, self._adot1 = state.integral, state.rate
        self._error_prev = error
        return update.output


class PbsmcBatch(BatchController):
    """B PBSMC loops stepped together, each with gains of its own: the batched controller.

    The same law as :class:`PbsmcController` (the same :func:`pbsmc_update`), over (B,)
    arrays; the bookkeeping (inactive loops, resets by mask) is :class:`~.batch.BatchController`'s.
    """

    kind = PBSMC

    def __init__(self, controllers: Sequence[PbsmcController]) -> None:
        """The batch of the gains and lower bounds of ``controllers``, all at rest."""
        super().__init__(len(controllers), len(PbsmcState._fields))
        gains = [c.gains for c in controllers]
        self._gains = tuple(
            np.array([getattr(g, name) for g in gains], dtype=np.float64)
            for name in ("lambda_", "force_bound", "kp", "ki", "kd")
        )
        self._lower = np.array([c.lower_bound for c in controllers], dtype=np.float64)

    def _update(
        self, previous: State, error: FloatArray, dt: FloatArray
    ) -> tuple[FloatArray, FloatArray, State]:
        h, upper, kp, ki, kd = self._gains
        update = pbsmc_update((h, upper, kp, ki, kd), self._lower, PbsmcState(*previous), error, dt)
        return update.output, update.unsaturated, tuple(update.state)

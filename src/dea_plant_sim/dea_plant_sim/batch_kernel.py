"""The batched plant's step, compiled (numba): many plants of eq. (15) advanced in one call.

Each plant takes the exponential Rosenbrock-Euler step of
:class:`~dea_plant_sim.integrator.ExponentialEulerStepper`, ``x1 = x0 + h phi1(h J) f0``: the
last column of the exponential of the augmented matrix ``h [[J, f0], [0, 0]]`` (7 x 7), by
scaling and squaring with a Taylor series of degree 23 (Paterson-Stockmeyer) on the matrix
halved to 1-norm <= 2 (the remainder is under a double's rounding there).

Why compiled, and laid out this way. Stepping hundreds of plants with numpy spends the time in
per-call overhead and in temporaries, and a stack of exponentials must square every matrix as
often as the one that needs it most. Here the plants are the innermost axis of every array
(``LANES`` at a time: one plant per vector lane, which the compiler vectorises), each plant
squares only as often as its own norm asks (the lanes that are done keep their value), and
the loop over a record's steps runs inside the compiled code.

Each plant's numbers depend on its own parameters and inputs only: the arithmetic of a lane is
the same whichever lane it is in (no fused multiply-adds or reassociation, which could differ
between the vector body and the scalar remainder), so a batch split in any way, over processes
or machines, gives the same numbers bit for bit. The kernel imports nothing of ROS; numba
compiles it on first use and caches the machine code beside this file.
"""

from __future__ import annotations

import math
from typing import Final

import numba
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

LANES: Final[int] = 32
"""Plants advanced together by the compiled loop (measured: 16 and 64 are slower)."""

# rows of a lane table (:func:`dea_plant_sim.batch.lane_table`): one column per plant
MASS, SPRING, DAMPING = 0, 1, 2  # m (kg), k (N/m), eta0 (N s/m)
BRANCH_STIFFNESS = 3  # rows 3-6: k1..k4 (N/m)
BRANCH_RATE = 7  # rows 7-10: k_i / eta_i (1/s)
FORCE_B, FORCE_C, FORCE_D = 11, 12, 13  # eq. (14): N/(V^2 m^2), N/(V^2 m), N/V^2
EXTERNAL_FORCE = 14  # N
VELOCITY_SCALE = 15  # 1/s, a power of two (the velocity is integrated in its units)
TABLE_ROWS: Final[int] = 16

_N = 7  # the augmented matrix: the state (z1..z4, x, x'), and the constant input's column
_X, _V = 4, 5  # the position's and the velocity's rows
# The Taylor series of degree 23 on a matrix of 1-norm <= 2: the remainder is below
# 2^24 / 24! (1 + 2 / 25 + ...) = 3e-17, under a double's rounding of the exponential (whose
# norm is >= e^-2 there). Paterson-Stockmeyer: the powers A^0..A^5, then Horner's rule in A^6
# over four blocks of six terms (8 products), which degree 23 fills exactly.
_TAYLOR_DEGREE = 23
_TAYLOR_NORM = 2.0
_BLOCK = 6
_BLOCKS = _TAYLOR_DEGREE // _BLOCK + 1
# 1/k! for k = 0..23 laid out by block (row j: the coefficients of A^0..A^5 in block j)
BLOCK_COEFFICIENTS: Final[FloatArray] = np.array(
    [
        [
            1.0 / math.factorial(j * _BLOCK + i) if j * _BLOCK + i <= _TAYLOR_DEGREE else 0.0
            for i in range(_BLOCK)
        ]
        for j in range(_BLOCKS)
    ]
)


@numba.njit(cache=True)
def _product_rows(a: FloatArray, b: FloatArray, out: FloatArray, lanes: int) -> None:
    """Rows 0-5 of a @ b for each lane (row 6 of every matrix here is known: the caller's)."""
    for i in range(_N - 1):
        for j in range(_N):
            for w in range(lanes):
                out[i, j, w] = (
                    a[i, 0, w] * b[0, j, w]
                    + a[i, 1, w] * b[1, j, w]
                    + a[i, 2, w] * b[2, j, w]
                    + a[i, 3, w] * b[3, j, w]
                    + a[i, 4, w] * b[4, j, w]
                    + a[i, 5, w] * b[5, j, w]
                    + a[i, 6, w] * b[6, j, w]
                )


@numba.njit(cache=True)
def _last_column(a: FloatArray, out: FloatArray, lanes: int) -> None:
    """Rows 0-5 of the last column of a @ a, each lane (the last squaring: all that is used)."""
    for i in range(_N - 1):
        for w in range(lanes):
            out[i, 6, w] = (
                a[i, 0, w] * a[0, 6, w]
                + a[i, 1, w] * a[1, 6, w]
                + a[i, 2, w] * a[2, 6, w]
                + a[i, 3, w] * a[3, 6, w]
                + a[i, 4, w] * a[4, 6, w]
                + a[i, 5, w] * a[5, 6, w]
                + a[i, 6, w] * a[6, 6, w]
            )


@numba.njit(cache=True)
def _block_sum(
    powers: FloatArray,
    coefficients: FloatArray,
    addend: FloatArray,
    out: FloatArray,
    lanes: int,
    add: bool,
) -> None:
    """Set out to sum_p coefficients[p] A^p, plus rows 0-5 of ``addend`` if ``add``; each lane.

    A^0 is the identity and row 6 of every other power is zero: only their other entries are
    read.
    """
    for i in range(_N - 1):
        for j in range(_N):
            identity = coefficients[0] if i == j else 0.0
            for w in range(lanes):
                total = (
                    identity
                    + coefficients[1] * powers[1, i, j, w]
                    + coefficients[2] * powers[2, i, j, w]
                    + coefficients[3] * powers[3, i, j, w]
                    + coefficients[4] * powers[4, i, j, w]
                    + coefficients[5] * powers[5, i, j, w]
                )
                out[i, j, w] = total + addend[i, j, w] if add else total
    for j in range(_N):
        identity = coefficients[0] if j == _N - 1 else 0.0
        for w in range(lanes):
            out[_N - 1, j, w] = identity


@numba.njit(cache=True)
def _advance_lanes(
    x: FloatArray,
    u: FloatArray,
    h: FloatArray,
    table: FloatArray,
    powers: FloatArray,
    top: FloatArray,
    result: FloatArray,
    scratch: FloatArray,
    halvings: NDArray[np.int64],
    lanes: int,
) -> None:
    """One step of ``lanes`` plants, in place.

    x (6, W): the states (m and m/s); u (W,): the voltages held over the step (V); h (W,):
    the steps' lengths (s; 0: the plant stays); table (TABLE_ROWS, W).

    The work arrays (powers (6, 7, 7, W); top, result, scratch (7, 7, W)) come with powers[0]
    the identity, row 6 of powers[1:] and of top zero, and row 6 of scratch (0, ..., 0, 1);
    they leave them so.
    """
    a = powers[1]
    for w in range(lanes):
        step, s, mass = h[w], table[VELOCITY_SCALE, w], table[MASS, w]
        pos, vel = x[_X, w], x[_V, w]
        uu = u[w] * u[w]
        spring = 0.0
        for i in range(4):
            rate = table[BRANCH_RATE + i, w]
            stiffness = table[BRANCH_STIFFNESS + i, w]
            spring += stiffness * x[i, w]
            # eq. (15), second line: z_i' = x' - (k_i / eta_i) z_i; rows 1-4 of (A.2)
            a[i, i, w] = -rate * step
            a[i, _V, w] = step * s
            a[i, 6, w] = (vel - rate * x[i, w]) * step
            # row 6 of (A.2): -(1/m) k_i z_i, the velocity in units of s
            a[_V, i, w] = -stiffness / mass * step / s
        a[_X, _V, w] = step * s
        a[_X, 6, w] = vel * step
        # eq. (15) first line with F of eq. (14): dF/dx = U^2 (2 b x + c)
        b, c = table[FORCE_B, w], table[FORCE_C, w]
        force = uu * ((b * pos + c) * pos + table[FORCE_D, w]) + table[EXTERNAL_FORCE, w]
        a[_V, _X, w] = (uu * (2.0 * b * pos + c) - table[SPRING, w]) / mass * step / s
        a[_V, _V, w] = -table[DAMPING, w] / mass * step
        a[_V, 6, w] = (
            (force - table[DAMPING, w] * vel - table[SPRING, w] * pos - spring) / mass * step / s
        )
        # halve to 1-norm <= _TAYLOR_NORM (the largest column sum)
        norm = 0.0
        for j in range(_N):
            column = 0.0
            for i in range(_N - 1):
                column += abs(a[i, j, w])
            norm = max(norm, column)
        halvings[w] = (
            math.ceil(math.log2(norm / _TAYLOR_NORM))
            if math.isfinite(norm) and norm > _TAYLOR_NORM
            else 0
        )
        scale = math.ldexp(1.0, -halvings[w])  # exact: a power of two
        for i in range(_N - 1):
            for j in range(_N):
                a[i, j, w] *= scale
    for p in range(2, _BLOCK):
        _product_rows(powers[p - 1], a, powers[p], lanes)
    _product_rows(powers[_BLOCK - 1], a, top, lanes)  # A^6
    coefficients = BLOCK_COEFFICIENTS
    _block_sum(powers, coefficients[_BLOCKS - 1], result, result, lanes, False)
    for block in range(_BLOCKS - 2, -1, -1):  # Horner's rule in A^6
        _product_rows(top, result, scratch, lanes)
        _block_sum(powers, coefficients[block], scratch, result, lanes, True)
    # square each lane as often as it was halved (row 6 of result and scratch: 0, ..., 0, 1).
    # While every lane squares the two buffers swap; then a lane that is done keeps its value
    # (squaring it on could underflow into subnormals, which are slow). The last squaring
    # computes only the last column, the one the step uses.
    least, most = halvings[0], halvings[0]
    for w in range(1, lanes):
        least, most = min(least, halvings[w]), max(most, halvings[w])
    current, other = result, scratch
    for squaring in range(most):
        if squaring == most - 1:
            _last_column(current, other, lanes)
        else:
            _product_rows(current, current, other, lanes)
        if squaring < least:
            current, other = other, current
        else:
            for i in range(_N - 1):
                for j in range(_N):
                    for w in range(lanes):
                        if squaring < halvings[w]:
                            current[i, j, w] = other[i, j, w]
    # the last column is h phi1(h J) f0 (its velocity in units of s); a plant that turned
    # non-finite is NaN from here on
    for w in range(lanes):
        current[_V, 6, w] *= table[VELOCITY_SCALE, w]
        finite = True
        for i in range(_N - 1):
            x[i, w] += current[i, 6, w]
            finite = finite and math.isfinite(x[i, w])
        if not finite:
            for i in range(_N - 1):
                x[i, w] = math.nan


@numba.njit(cache=True)
def run(
    state: FloatArray,
    table: FloatArray,
    voltages: FloatArray,
    lengths: FloatArray,
    positions: FloatArray,
) -> None:
    """Advance B plants through S steps in place, and keep each one's position after each.

    state (6, B): z1..z4, x (m) and x' (m/s); table
    (TABLE_ROWS, B); voltages and lengths (S, B): each step's voltage (V, already within the
    amplifier's limits) and length (s, >= 0); positions (S, B) (m) is written.
    """
    plants = state.shape[1]
    x = np.empty((_N - 1, LANES))
    u = np.empty(LANES)
    h = np.empty(LANES)
    lane_table = np.ones((TABLE_ROWS, LANES))
    powers = np.zeros((_BLOCK, _N, _N, LANES))
    for i in range(_N):
        powers[0, i, i, :] = 1.0
    top = np.zeros((_N, _N, LANES))
    result = np.zeros((_N, _N, LANES))
    scratch = np.zeros((_N, _N, LANES))
    scratch[_N - 1, _N - 1, :] = 1.0
    halvings = np.zeros(LANES, dtype=np.int64)
    for first in range(0, plants, LANES):
        lanes = min(LANES, plants - first)
        for w in range(lanes):
            for r in range(TABLE_ROWS):
                lane_table[r, w] = table[r, first + w]
            for i in range(_N - 1):
                x[i, w] = state[i, first + w]
        for k in range(voltages.shape[0]):
            for w in range(lanes):
                u[w] = voltages[k, first + w]
                h[w] = lengths[k, first + w]
            _advance_lanes(x, u, h, lane_table, powers, top, result, scratch, halvings, lanes)
            for w in range(lanes):
                positions[k, first + w] = x[_X, w]
        for w in range(lanes):
            for i in range(_N - 1):
                state[i, first + w] = x[i, w]

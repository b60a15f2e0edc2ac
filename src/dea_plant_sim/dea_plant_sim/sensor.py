"""Displacement sensor model: Keyence LK-H085 laser read by a 16-bit ADC.

Section 2.2 of the paper: the laser sensor maps -20 mm .. 20 mm onto
-10 V .. 10 V, which the dSPACE MicroLabBox samples with a 16-bit ADC. The
model adds Gaussian noise to the true position, clips to the measuring range
(the output rails) and rounds to the nearest of the 2**bits equally spaced ADC
levels that span the range.

The noise defaults to the laser's repeatability, 0.1 um
(``LK_H085_REPEATABILITY``): the figure Keyence's LK-H series specifications
give for the LK-H080/LK-H085 heads, taken here as one standard deviation. The
datasheet could not be retrieved on the machine this was written on, so the
figure is as recalled; a repeatability is measured on a still target under
the maker's averaging settings, so an unaveraged loop at 1-10 kHz may see
more. Give ``noise_std`` your own sensor's figure; 0 gives a noise-free
sensor (the ADC's quantisation only).

The levels follow a bipolar ADC's codes: one LSB is
``(range_max - range_min) / 2**bits`` and level i is ``range_min + i * LSB``
for i = 0 .. 2**bits - 1. So ``range_min`` is the lowest level, the highest is
one LSB below ``range_max`` (a full-scale +10 V input reads code 32767), and
for the default symmetric range 0 m is a level, so a plant at rest reads 0.
With the defaults one LSB is 40 mm / 65536 = 0.61 um.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

MAX_BITS = 53  # beyond this the level index is no longer exact in a float
LK_H085_REPEATABILITY = 1.0e-7  # m, 0.1 um: the default noise_std (see the module's doc)


class LaserSensor:
    """Quantising, saturating position sensor with seeded Gaussian noise.

    Args:
        range_min: Lower end of the measuring range (m).
        range_max: Upper end of the measuring range (m).
        bits: ADC resolution; the range is covered by ``2**bits`` levels.
        noise_std: Standard deviation of the additive Gaussian noise (m),
            applied before clipping and quantisation; the LK-H085's
            repeatability by default.
        seed: Seed of the :func:`numpy.random.default_rng` noise generator.

    Raises:
        ValueError: If the range is not finite with ``range_min < range_max``,
            ``bits`` is not an int in 1..53, ``noise_std`` is not finite and
            >= 0, or ``seed`` is not a non-negative int.

    """

    def __init__(
        self,
        range_min: float = -0.02,
        range_max: float = 0.02,
        bits: int = 16,
        noise_std: float = LK_H085_REPEATABILITY,
        seed: int = 0,
    ) -> None:
        """Validate and store the sensor configuration."""
        if not (math.isfinite(range_min) and math.isfinite(range_max)):
            msg = f"sensor range must be finite, got [{range_min!r}, {range_max!r}]"
            raise ValueError(msg)
        if not range_min < range_max:
            msg = f"range_min must be < range_max, got [{range_min!r}, {range_max!r}]"
            raise ValueError(msg)
        if isinstance(bits, bool) or not isinstance(bits, int):
            msg = f"bits must be an int, got {bits!r}"
            raise ValueError(msg)
        if not 1 <= bits <= MAX_BITS:
            msg = f"bits must be in 1..{MAX_BITS}, got {bits!r}"
            raise ValueError(msg)
        if not (math.isfinite(noise_std) and noise_std >= 0.0):
            msg = f"noise_std must be finite and >= 0, got {noise_std!r}"
            raise ValueError(msg)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            msg = f"seed must be a non-negative int, got {seed!r}"
            raise ValueError(msg)
        self._range_min = float(range_min)
        self._range_max = float(range_max)
        self._bits = bits
        self._noise_std = float(noise_std)
        self._seed = seed
        self._max_index = (1 << bits) - 1
        self._resolution = (self._range_max - self._range_min) / (1 << bits)
        self._rng = np.random.default_rng(seed)

    @property
    def range_min(self) -> float:
        """Lower end of the measuring range (m)."""
        return self._range_min

    @property
    def range_max(self) -> float:
        """Upper end of the measuring range (m)."""
        return self._range_max

    @property
    def bits(self) -> int:
        """ADC resolution (bits)."""
        return self._bits

    @property
    def noise_std(self) -> float:
        """Standard deviation of the additive noise (m)."""
        return self._noise_std

    @property
    def seed(self) -> int:
        """Seed used by :meth:`reset`."""
        return self._seed

    @property
    def resolution(self) -> float:
        """Quantisation step, one LSB (m): (range_max - range_min) / 2**bits."""
        return self._resolution

    @property
    def min_level(self) -> float:
        """Lowest reading, the lower rail (m); equals ``range_min``."""
        return self._range_min

    @property
    def max_level(self) -> float:
        """Highest reading, the upper rail (m): ``range_max`` minus one LSB."""
        return self._range_min + self._max_index * self._resolution

    def reset(self) -> None:
        """Re-seed the noise generator so the noise sequence starts over."""
        self._rng = np.random.default_rng(self._seed)

    def measure(self, position: float) -> float:
        """Return the sensor reading of a true position.

        Args:
            position: True position (m).

        Returns:
            The reading (m): noisy, clipped to the range, and equal to one of
            the ``2**bits`` quantisation levels ``range_min + i * resolution``.

        Raises:
            ValueError: If ``position`` is not finite.

        """
        if not math.isfinite(position):
            msg = f"position must be finite, got {position!r}"
            raise ValueError(msg)
        value = float(position)
        if self._noise_std > 0.0:
            value += self._noise_std * float(self._rng.standard_normal())
        # the sensor output saturates at its rails
        value = min(max(value, self._range_min), self._range_max)
        # nearest level, halves rounded up
        index = math.floor((value - self._range_min) / self._resolution + 0.5)
        index = min(max(index, 0), self._max_index)
        return self._range_min + index * self._resolution

    def noise_sequence(self, count: int) -> NDArray[np.float64]:
        """The noise (m) ``count`` readings from a reset add, in order, as :meth:`measure` would.

        From a fresh generator of the sensor's seed (this sensor's own is not advanced): the
        readings of B sensors of one configuration, for a batch of simulated loops.
        """
        if self._noise_std == 0.0:
            return np.zeros(count)
        return self._noise_std * np.random.default_rng(self._seed).standard_normal(count)

    def levels(self, values: NDArray[np.float64]) -> NDArray[np.float64]:
        """The readings of noisy positions (m), element-wise: :meth:`measure` after its noise.

        Clipped to the range and rounded to the nearest level; NaN stays NaN (a failed plant).
        """
        value = np.minimum(np.maximum(values, self._range_min), self._range_max)
        index = np.floor((value - self._range_min) / self._resolution + 0.5)
        index = np.minimum(np.maximum(index, 0), self._max_index)
        return self._range_min + index * self._resolution

    def at_rail(self, value: float) -> bool:
        """Tell whether a reading sits at (or beyond) either end of the range.

        A value within half an LSB of the lowest or highest level (or beyond
        them) is on the rail: the true position may lie anywhere past it.
        NaN is not on a rail.
        """
        half = 0.5 * self._resolution
        return value <= self.min_level + half or value >= self.max_level - half

    def __repr__(self) -> str:
        """Describe the configuration."""
        return (
            f"LaserSensor(range_min={self._range_min!r}, range_max={self._range_max!r},"
            f" bits={self._bits!r}, noise_std={self._noise_std!r}, seed={self._seed!r})"
        )

"""Log a burst of bad inputs once, not once per sample."""

from __future__ import annotations

from collections.abc import Callable


class BurstLog:
    """Reports the first bad input of a burst and, on recovery, how many the burst had."""

    def __init__(self, log: Callable[[str], None]) -> None:
        """``log`` receives one line per burst start and one per burst end."""
        self._log = log
        self._burst = 0
        self.total = 0

    @property
    def in_burst(self) -> bool:
        """Whether the last input was bad."""
        return self._burst > 0

    def bad(self, what: str) -> None:
        """Count a bad input; log it if it starts a burst."""
        self.total += 1
        self._burst += 1
        if self._burst == 1:
            self._log(f"{what} (further ones are counted until inputs recover)")

    def good(self, what: str = "inputs") -> None:
        """A good input: log the end of a burst, if one was running."""
        if self._burst:
            self._log(f"{what} recovered after {self._burst} rejected")
            self._burst = 0

"""The driver's I/O thread: frames with the device, one exchange per sample period (ROS-free).

A broken link is closed and reopened every ``reconnect_period`` s until it comes back; the
safety layer (in :class:`~dea_hardware.driver.HardwareDriver`) holds 0 V meanwhile. Any other
exception ends the thread as a fault, handed to ``on_error``, never silently. The node sees
each exchange, each lost link and each error through the callbacks it gives.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Protocol

from dea_hardware.driver import Exchange, HardwareDriver
from dea_hardware.links import DeviceLink, LinkError


class Logger(Protocol):
    """What the thread logs through (an rclpy logger)."""

    def info(self, message: str) -> object:
        """Log ``message`` at INFO."""

    def warning(self, message: str, *, throttle_duration_sec: float) -> object:
        """Log ``message`` at WARN, at most once per ``throttle_duration_sec``."""


class DeviceIoThread:
    """Exchanges with the device on a thread of its own until stopped."""

    def __init__(
        self,
        driver: HardwareDriver,
        *,
        open_link: Callable[[], DeviceLink],
        reconnect_period: float,
        on_exchange: Callable[[Exchange], None],
        on_link_lost: Callable[[LinkError], None],
        on_error: Callable[[BaseException, HardwareDriver], None],
        logger: Logger,
        device: str,
    ) -> None:
        self._driver = driver
        self._open_link = open_link
        self._reconnect_period = reconnect_period
        self._on_exchange = on_exchange
        self._on_link_lost = on_link_lost
        self._on_error = on_error
        self._logger = logger
        self._device = device
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="device_io", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop exchanging; wait for the thread unless called from it."""
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)

    def _run(self) -> None:
        try:
            self._exchange_until_stopped()
        except Exception as error:  # any: that is the point
            self._on_error(error, self._driver)

    def _exchange_until_stopped(self) -> None:
        driver = self._driver
        while not self._stop.is_set():
            if driver.link_down:
                self._reconnect()
                continue
            try:
                exchange = driver.exchange()
            except LinkError as error:
                self._on_link_lost(error)
                continue
            self._on_exchange(exchange)

    def _reconnect(self) -> None:
        self._driver.close_link()
        if self._stop.wait(self._reconnect_period):
            return
        try:
            link = self._open_link()
        except LinkError as error:
            self._logger.warning(f"device link still down: {error}", throttle_duration_sec=10)
            return
        self._driver.link_restored(link)
        self._logger.info(f"device link restored: {self._device}")

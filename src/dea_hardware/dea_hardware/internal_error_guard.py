"""The driver node's exception guard: an exception in a callback is a fault, not a death.

rclpy lets an exception out of a callback end the executor's spin, and so the process, with
the amplifier still at the last voltage sent until the device's watchdog. A method wrapped by
:func:`guarded` hands its exception to the node's ``_internal_error`` instead (0 V at once and
the lifecycle's ErrorProcessing path) and returns a fallback: a service answers
``success: false``, a transition ``ERROR``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, Protocol, TypeVar

from rclpy.lifecycle import TransitionCallbackReturn

Callback = TypeVar("Callback", bound=Callable[..., Any])


class InternalErrorSink(Protocol):
    """What a guarded method's node does with an exception."""

    def _internal_error(self, where: str, error: BaseException) -> None: ...


def failed_response(args: tuple[Any, ...]) -> Any:  # noqa: ANN401 (any service's response)
    """A service's response (the callback's second argument) answering ``success: false``."""
    response = args[-1]
    response.success = False
    if hasattr(response, "message"):
        response.message = "internal error: 0 V; see /diagnostics"
    return response


def no_value(args: tuple[Any, ...]) -> None:
    """What a subscription's or a timer's callback returns: nothing."""
    del args


def error_return(args: tuple[Any, ...]) -> TransitionCallbackReturn:
    """What a lifecycle transition returns: ``ERROR`` (to ErrorProcessing)."""
    del args
    return TransitionCallbackReturn.ERROR


def guarded(
    where: str, fallback: Callable[[tuple[Any, ...]], Any] = no_value
) -> Callable[[Callback], Callback]:
    """A method of the node whose exception is a fault (``INTERNAL_ERROR``), not a death.

    The exception goes to the node's ``_internal_error(where, error)``; the callback returns
    ``fallback(args)``.
    """

    def decorate(method: Callback) -> Callback:
        @functools.wraps(method)
        def wrapper(self: InternalErrorSink, *args: Any) -> Any:  # noqa: ANN401
            try:
                return method(self, *args)
            except Exception as error:  # any: that is the point
                self._internal_error(where, error)
                return fallback(args)

        return wrapper  # type: ignore[return-value]

    return decorate

"""A lifecycle transition the current state does not have is refused, never fatal.

rclpy's change_state service raises ``RCLError: Transition is not registered`` out of its
callback (``activate`` twice, as ``ros2 lifecycle set`` does), which ends the spin and the
process; the rcl error comes from ``rclpy.impl``, rclpy's binding, the only place it is named.
"""

from __future__ import annotations

from collections.abc import Callable

from lifecycle_msgs.srv import ChangeState
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

# the rcl error of a transition that the current state does not have
RCLError = _rclpy.RCLError


def refuse_invalid_transitions(node: LifecycleNode, state: Callable[[], str]) -> None:
    """Make ``node``'s change_state service answer ``success: false`` to an invalid transition.

    ``state()`` names the node's state for the warning logged.
    """
    service = node._service_change_state  # rclpy offers no hook for this
    change_state = service.callback

    def refusing(
        request: ChangeState.Request, response: ChangeState.Response
    ) -> ChangeState.Response:
        try:
            return change_state(request, response)
        except RCLError as error:
            transition = request.transition
            node.get_logger().warning(
                f"lifecycle transition {transition.id} {transition.label!r} refused in "
                f"state {state()}: {error}"
            )
            response.success = False
            return response

    service.callback = refusing


def trigger(
    node: LifecycleNode, transition: Callable[[], TransitionCallbackReturn], state: str
) -> TransitionCallbackReturn | None:
    """A transition the node makes itself; None (logged) if ``state`` does not have it."""
    try:
        return transition()
    except RCLError as error:
        node.get_logger().warning(f"transition refused in state {state}: {error}")
        return None

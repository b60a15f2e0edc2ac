"""A node with parameter services of its own that hold list requests unanswered.

Its list_parameters and get_parameters services stand in for rclpy's (one parameter, ``gain``
2.5): the first ``held`` list requests (all, with None) are held, as requests whose answer was
lost; the services are reentrant on a multi-threaded executor, so the others are answered.

Run as a script, ``python parameter_server.py DOMAIN``, it holds every request and prints a line
per list request, flushed: a peer that asks can be watched, then killed while it waits.
"""

from __future__ import annotations

import sys
import threading

import rclpy
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node

NAME = "forgetful_node"


class ParameterServer:
    """The node ``forgetful_node`` on ``domain_id``, spun on threads of its own."""

    NAME = NAME

    def __init__(self, domain_id: int, held: int | None) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node(NAME, context=self.context, start_parameter_services=False)
        self.held = held
        self.list_requests = 0
        self._release = threading.Event()
        group = ReentrantCallbackGroup()
        self.node.create_service(
            ListParameters, "~/list_parameters", self._on_list, callback_group=group
        )
        self.node.create_service(
            GetParameters, "~/get_parameters", self._on_get, callback_group=group
        )
        # a thread per held request, and one to answer
        self._executor = MultiThreadedExecutor(num_threads=8, context=self.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._executor.spin, daemon=True)
        self._thread.start()

    def _on_list(
        self, _request: ListParameters.Request, response: ListParameters.Response
    ) -> ListParameters.Response:
        self.list_requests += 1
        if self.held is None:
            print(f"list request {self.list_requests}", flush=True)
        if self.held is None or self.list_requests <= self.held:
            self._release.wait()
        response.result.names = ["gain"]
        return response

    def _on_get(
        self, request: GetParameters.Request, response: GetParameters.Response
    ) -> GetParameters.Response:
        assert list(request.names) == ["gain"]
        response.values = [ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=2.5)]
        return response

    def close(self) -> None:
        """Answer the held requests and leave the domain."""
        self._release.set()
        self._executor.shutdown(timeout_sec=5.0)
        self.context.try_shutdown()
        self._thread.join(timeout=5)


if __name__ == "__main__":
    ParameterServer(int(sys.argv[1]), held=None)
    threading.Event().wait()  # until killed

"""Synthetic loop bags for tests and benchmarks: given samples, in the recorder's layout."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from dea_controller.recording.bag_writer import BagWriter
from dea_controller.recording.message_types import typestore_for
from dea_interfaces.contract import (
    DISPLACEMENT_TOPIC,
    DISPLACEMENT_TYPE,
    REFERENCE_TOPIC,
    REFERENCE_TYPE,
    VOLTAGE_COMMAND_TOPIC,
    VOLTAGE_COMMAND_TYPE,
    absolute,
)


def write_loop_bag(
    path: Path,
    *,
    displacement: tuple[Iterable[int], Iterable[float]] | None,
    reference: tuple[Iterable[int], Iterable[float], Iterable[float]] | None,
    voltage: tuple[Iterable[int], Iterable[float]] | None = None,
    custom_data: Mapping[str, str] | None = None,
    node_parameters: Mapping[str, Mapping[str, Any]] | None = None,
    frame_id: str = "dea_laser",
) -> None:
    """Write a bag of given displacement, reference and voltage command samples.

    Displacement ``(stamps_ns, m)``, reference ``(stamps_ns, m, m/s)``, voltage commands
    ``(stamps_ns, V)``: synthetic runs with known errors (tests, benchmarks), in exactly the
    layout the recorder writes; messages are serialized by rosbags. ``None`` leaves that topic
    out of the bag.
    """
    store = typestore_for([DISPLACEMENT_TYPE, REFERENCE_TYPE, VOLTAGE_COMMAND_TYPE])
    header_type = store.types["std_msgs/msg/Header"]
    time_type = store.types["builtin_interfaces/msg/Time"]

    def header(stamp: int) -> Any:  # noqa: ANN401 (a rosbags message class, built at run time)
        return header_type(
            stamp=time_type(sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000),
            frame_id=frame_id,
        )

    bag = BagWriter(path, custom_data)
    for node, params in (node_parameters or {}).items():
        bag.set_node_parameters(node, params)
    columns: list[tuple[str, str, Sequence[Any] | None, Callable[..., Any]]] = [
        (
            DISPLACEMENT_TOPIC,
            DISPLACEMENT_TYPE,
            displacement,
            lambda c, h, x: c(header=h, position=x, output_stopped=False),
        ),
        (
            REFERENCE_TOPIC,
            REFERENCE_TYPE,
            reference,
            lambda c, h, x, v: c(header=h, position=x, velocity=v, acceleration=0.0),
        ),
        (
            VOLTAGE_COMMAND_TOPIC,
            VOLTAGE_COMMAND_TYPE,
            voltage,
            lambda c, h, u: c(header=h, voltage=u),
        ),
    ]
    for name, msgtype, rows, make in columns:
        if rows is None:
            continue
        topic = absolute(name)
        bag.add_topic(topic, msgtype, store)
        cls = store.types[msgtype]
        for stamp, *values in zip(*rows, strict=True):
            message = make(cls, header(int(stamp)), *(float(v) for v in values))
            bag.write(topic, int(stamp), store.serialize_cdr(message, msgtype))
    bag.close()

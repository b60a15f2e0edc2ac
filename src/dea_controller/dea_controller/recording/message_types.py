"""Message definitions for rosbags: its Jazzy types, and the workspace's own from their .msg files.

A bag's channels embed each message type's full definition; rosbags knows ROS 2 Jazzy's
standard types, and a type it lacks (``dea_interfaces``') is read from the ``.msg`` file its
package installs, as ``ros2 bag record`` would find it.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore


class MessageTypeNotFoundError(LookupError):
    """Neither rosbags' Jazzy types nor any ``share/<pkg>/msg/<Name>.msg`` define a type."""


def find_msg_file(msgtype: str) -> Path:
    """``<prefix>/share/<pkg>/msg/<Name>.msg`` of ``pkg/msg/Name`` on AMENT_PREFIX_PATH."""
    package, _, name = msgtype.split("/")
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        candidate = Path(prefix, "share", package, "msg", f"{name}.msg")
        if prefix and candidate.is_file():
            return candidate
    msg = f"no definition of {msgtype}: not a Jazzy type and no {package}/msg/{name}.msg installed"
    raise MessageTypeNotFoundError(msg)


def typestore_for(msgtypes: Iterable[str]) -> Typestore:
    """The Jazzy typestore of rosbags plus each of ``msgtypes`` it lacks, from its .msg file."""
    store = get_typestore(Stores.ROS2_JAZZY)
    for msgtype in msgtypes:
        if msgtype not in store.fielddefs:
            text = find_msg_file(msgtype).read_text(encoding="utf-8")
            store.register(get_types_from_msg(text, msgtype))
    return store

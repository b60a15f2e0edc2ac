"""The QoS of the suite's topics (:mod:`dea_interfaces.contract` names them)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# The loop's topics: reliable and volatile like the ROS default profile, but publishers keep the
# last 10 s at 1 kHz: a reliable reader that falls behind (a recorder, while the loop's nodes
# hold the CPU) gets every sample late instead of losing those the history no longer holds. Over
# UDP (a recorder on another host) a reader that lags overflows its socket's buffer, and what the
# kernel dropped is sent again only if the writer still has it: with a second's history, a
# recorder seconds behind (the loop under SCHED_FIFO beside two CPU hogs) lost 8-18 % of a run.
# A few MB per publisher at most (messages of about 100 bytes)...
LOOP_QOS = QoSProfile(depth=10_000)
# ... and keep-last-1 for the two ends of the loop itself: a controller or plant that falls
# behind acts on the newest sample or command, never works through a queue of stale ones (which
# would add the queue's length to the loop's delay). Compatible with any publisher.
LATEST_QOS = QoSProfile(depth=1)

# The reference is published ahead of the loop in bursts; a late-joining controller must still
# receive what was published before it matched, hence transient local with a deep history.
REFERENCE_HISTORY_DEPTH = 2000
REFERENCE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=REFERENCE_HISTORY_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

# The live tracking errors: one message per period of the reference; a view or a recorder that
# joins late still receives the periods before it (at 1 Hz, the last quarter of an hour).
TRACKING_ERRORS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

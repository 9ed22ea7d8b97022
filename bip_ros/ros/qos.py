"""The named QoS profiles of bip_ros, each chosen on purpose (table: docs/INTERFACES.md).

Rule: every publisher is RELIABLE, so a subscriber with any reliability (``ros2 topic echo``,
a default ``QoSProfile(depth=10)``) gets its messages; every subscription is VOLATILE, so a
publisher with any durability (``ros2 topic pub``, a third-party tracker) is accepted. State
topics are published TRANSIENT_LOCAL so late joiners that ask for it get the last value; a
volatile subscriber matches a transient-local publisher (it just gets no history).
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ['SENSOR_QOS', 'STREAM_QOS', 'COMMAND_QOS', 'RELIABLE_QOS', 'LATCHED_QOS',
           'STATE_SUB_QOS', 'STATE_REPEAT_S']

#: Subscriptions to sensor streams (hand, pressures at 30-500 Hz): best effort, keep last 5,
#: volatile: a late sample is worth nothing, and it accepts reliable and best-effort publishers.
SENSOR_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT,
                        history=HistoryPolicy.KEEP_LAST, depth=5,
                        durability=DurabilityPolicy.VOLATILE)
#: Publishers of sensor streams (hand, /pam/state, /pam/sensor): reliable, keep last 5, so a
#: default (reliable) subscriber gets them; with keep-last the writer never blocks, and
#: best-effort readers (SENSOR_QOS) still get best-effort delivery.
STREAM_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                        depth=5, durability=DurabilityPolicy.VOLATILE)
#: Commands and trajectories (/bip/trajectory, /pam/valve_command), both ends: reliable,
#: keep last 1 (only the newest matters), volatile.
COMMAND_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                         depth=1, durability=DurabilityPolicy.VOLATILE)
#: Observers that must see every message of a command stream (the graph monitor, tests that
#: check each published trajectory against the one before): reliable, keep last 50, volatile.
#: A keep-last-1 reader drops a message whenever its executor falls one period behind.
OBSERVER_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                          history=HistoryPolicy.KEEP_LAST, depth=50,
                          durability=DurabilityPolicy.VOLATILE)
#: Reliable streams where a short backlog is fine (/pam/reference, /bip/phase, /diagnostics),
#: both ends: reliable, keep last 10, volatile (= the rclpy default profile).
RELIABLE_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                          depth=10, durability=DurabilityPolicy.VOLATILE)
#: Publishers of state that late joiners need (/human/tracking, /bip/active): reliable,
#: keep last 1, transient local.
LATCHED_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                         depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Subscriptions to those state topics: reliable, keep last 10 (no transition is lost when
#: two come at once), volatile, so a volatile publisher (``ros2 topic pub``) is accepted too.
STATE_SUB_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                           history=HistoryPolicy.KEEP_LAST, depth=10,
                           durability=DurabilityPolicy.VOLATILE)
#: ``/human/tracking`` publishers send their state again this often (s), so a volatile
#: subscriber that joined after the last change (the smoother starting after the tracker)
#: has it within this time.
STATE_REPEAT_S = 1.0

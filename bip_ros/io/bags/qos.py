"""The offered QoS profiles a bag's connections record (``offered_qos_profiles`` in the
metadata), written the way a Jazzy publisher reports them. Used by the bag writer and by the
recorder node."""
from __future__ import annotations

__all__ = ['offered_qos']


def offered_qos(reliable: bool, depth: int):
    """An offered QoS profile the way a Jazzy publisher reports it (infinite durations)."""
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)
    infinite = QosTime(9223372036, 854775807)
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=depth,
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.VOLATILE,
        deadline=infinite,
        lifespan=infinite,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=infinite,
        avoid_ros_namespace_conventions=False,
    )

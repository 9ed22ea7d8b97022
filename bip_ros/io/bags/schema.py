"""What a demonstration bag holds: topic names, message types, the ``custom_data`` key of the
time origin, the decoded :class:`Stream`, and the Jazzy message typestore that (de)serializes
them (through ``rosbags``, without ROS)."""
from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np

__all__ = [
    'HAND_TOPIC',
    'REFERENCE_TOPIC',
    'STATE_TOPIC',
    'HAND_DOF_NAMES',
    'POINT_STAMPED',
    'POSE_STAMPED',
    'JOINT_STATE',
    'SUPPORTED_TYPES',
    'START_TIME_KEY',
    'Stream',
    'typestore',
]

HAND_TOPIC = '/human/right_hand'
REFERENCE_TOPIC = '/pam/reference'
STATE_TOPIC = '/pam/state'
HAND_DOF_NAMES = ['hand_x', 'hand_y', 'hand_z']

POINT_STAMPED = 'geometry_msgs/msg/PointStamped'
POSE_STAMPED = 'geometry_msgs/msg/PoseStamped'
JOINT_STATE = 'sensor_msgs/msg/JointState'
SUPPORTED_TYPES = (POINT_STAMPED, POSE_STAMPED, JOINT_STATE)

#: custom_data key holding the absolute time (ns) that the recording's relative times start from;
#: it makes ``read_recording(write_recording(r))`` reproduce ``r``'s times exactly, and is removed
#: from ``Recording.info`` on reading.
START_TIME_KEY = 'bip_ros.start_time_ns'


class Stream(NamedTuple):
    """One topic's samples: ``t`` (N,) s from the bag's origin, ``values`` (N, d), column names."""

    t: np.ndarray
    values: np.ndarray
    names: list[str]


@lru_cache(maxsize=1)
def typestore():
    """The ROS 2 Jazzy message types of ``rosbags`` (built once)."""
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)

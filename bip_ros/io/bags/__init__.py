"""Demonstration bags: rosbag2 directories in MCAP storage, written and read without ROS.

A demonstration bag holds ``/human/right_hand`` (``geometry_msgs/msg/PointStamped``),
``/pam/reference`` and ``/pam/state`` (``sensor_msgs/msg/JointState``, ``position`` in Pa);
descriptive facts live in the metadata ``custom_data``.

- :mod:`.write`: :class:`ChunkedBagWriter`, :func:`write_recording` (``rosbags``, metadata
  version 9, MCAP storage, atomic rename onto the final name);
- :mod:`.read`: :func:`read_recording`, :func:`read_streams`, :func:`load_demonstration`,
  :func:`find_bags` (``rosbags`` first, then :mod:`.recover`);
- :mod:`.recover`: the ``mcap`` stream-reader path for damaged bags (up to the last complete
  chunk, with :class:`BagRecoveryWarning`);
- :mod:`.schema`: topic names, message types, :data:`START_TIME_KEY`, :class:`Stream`, the
  typestore; :mod:`.qos`: :func:`offered_qos`; :mod:`.errors`: :class:`BagError`.

Anything that cannot be read raises :class:`BagError` naming the bag or the file. Nothing here
imports ``rclpy``. :func:`resample` is re-exported from :mod:`bip_ros.io.timeseries`.
"""
from __future__ import annotations

from ..timeseries import resample
from .errors import BagError, BagRecoveryWarning
from .qos import offered_qos
from .read import find_bags, load_demonstration, read_recording, read_streams
from .schema import (HAND_DOF_NAMES, HAND_TOPIC, REFERENCE_TOPIC, START_TIME_KEY, STATE_TOPIC,
                     Stream, typestore)
from .write import DEFAULT_CHUNK_SIZE, ChunkedBagWriter, write_recording

__all__ = [
    'BagError',
    'BagRecoveryWarning',
    'Stream',
    'HAND_TOPIC',
    'REFERENCE_TOPIC',
    'STATE_TOPIC',
    'HAND_DOF_NAMES',
    'START_TIME_KEY',
    'DEFAULT_CHUNK_SIZE',
    'ChunkedBagWriter',
    'offered_qos',
    'typestore',
    'write_recording',
    'read_recording',
    'read_streams',
    'resample',
    'load_demonstration',
    'find_bags',
]

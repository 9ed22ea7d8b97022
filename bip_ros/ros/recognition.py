"""bip_node's side of recognition: the filter of a model file, and the ``bip/interaction``
message.

A model file with one primitive gives the usual filter (``core.filters.make_filter``); one with
several (``core.library``) gives a :class:`~bip_ros.core.recognition.Recogniser`, which offers
the same filter interface and answers ``ready`` False until it commits (bip_node then
publishes no trajectory: the smoother keeps the robot at rest).

``bip/interaction`` is a ``sensor_msgs/JointState``, like ``bip/phase``: ``name`` the
primitives, ``position`` their probabilities (summing to 1), ``effort`` 1.0 for the committed
primitive and 0.0 for the others (all 0 before a commit); stamped with the hand observation.
"""
from __future__ import annotations

from pathlib import Path

from sensor_msgs.msg import JointState

from bip_ros.core.filters import make_filter
from bip_ros.core.library import PrimitiveLibrary
from bip_ros.core.model import BipModel, ModelError
from bip_ros.core.recognition import RecognitionConfig, Recogniser

__all__ = ['load_filter', 'interaction_message']


def load_filter(path: Path, params: dict, kind: str, cfg: dict, muscle_names: list[str]
                ) -> tuple[BipModel, object]:
    """``(model, filter)`` of the model file ``path``: every primitive checked against the
    muscles and the hand (3 observed DoFs); several primitives give a ``Recogniser`` (EKF
    only) with bip_node's recognition parameters. Problems are ``ModelError``."""
    lib = PrimitiveLibrary.load(path)
    for name, model in zip(lib.names, lib.models):
        model.check_compatible(controlled_names=muscle_names)
        if len(model.observed_idx) != 3:
            raise ModelError(f'primitive {name} observes {len(model.observed_idx)} DoFs, '
                             'expected the hand (3)')
    if len(lib) == 1:
        return lib.first, make_filter(lib.first, kind, **cfg)
    if kind != 'ekf':
        raise ModelError(f'a model with several primitives runs the ekf filter, not {kind}')
    from bip_ros.core.filters import filter_config
    from bip_ros.core.reach import ReachConfig
    std = float(params['recognition_std_m'])
    rec = Recogniser(lib, filter_config('ekf', **cfg), RecognitionConfig(
        forgetting=float(params['recognition_forgetting']),
        commit_probability=float(params['commit_probability']),
        observation_std_m=std, reach=ReachConfig(observation_std_m=std)))
    return lib.first, rec


def interaction_message(rec: Recogniser, stamp) -> JointState:
    """The ``bip/interaction`` message of ``rec`` (module doc)."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(rec.names)
    msg.position = [float(p) for p in rec.probabilities]
    msg.effort = [1.0 if k == rec.committed else 0.0 for k in range(len(rec.names))]
    return msg

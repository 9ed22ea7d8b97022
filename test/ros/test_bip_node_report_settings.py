"""bip_node under ``bip-ros report --graph``'s settings runs the core path's filter and
interaction rules (one code path, one set of values): the node's filter config equals the
``BipPolicy`` config the core report builds, and with no override both take the model's
phase noise (in-process)."""
from __future__ import annotations

import numpy as np
from rclpy.parameter import Parameter

from bip_ros import paths
from bip_ros.core.filter import BipFilter
from bip_ros.core.filter_config import FilterConfig, resolve_phase_accel_noise
from bip_ros.core.model import BipModel
from bip_ros.experiment.graph_runner import bip_node_params
from bip_ros.experiment.run import core_policy_config
from bip_ros.ros.nodes.bip_node import BipNode


def _node(make_rig, **params) -> BipNode:
    node = BipNode(parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    make_rig(node)                      # autostart: configured and active
    assert node.filter is not None, node.transition_error
    return node


def test_report_settings_give_the_core_filter(make_rig):
    model = BipModel.load(paths.default_model_path())
    q = resolve_phase_accel_noise(model)          # what the report resolves and passes
    node = _node(make_rig, **bip_node_params(q))
    cfg = core_policy_config(q)
    assert type(node.filter) is BipFilter
    assert node.filter.config == cfg.filter
    assert node.interaction.config == cfg.interaction
    core = BipFilter(model, cfg.filter)
    assert node.filter.phase_accel_noise == core.phase_accel_noise == q
    np.testing.assert_array_equal(node.filter._R_diag, core._R_diag)


def test_defaults_take_the_models_noise(make_rig):
    model = BipModel.load(paths.default_model_path())
    node = _node(make_rig)
    core = BipFilter(model, FilterConfig())
    assert node.filter.phase_accel_noise == core.phase_accel_noise \
        == resolve_phase_accel_noise(model)
    np.testing.assert_array_equal(node.filter._R_diag, core._R_diag)
    # every setting bip_node does not set is the FilterConfig default the core path uses
    ours = {'phase_accel_noise', 'measurement_noise_scale', 'stillness_false_alarm',
            'max_rollout_samples'}
    for name, value in vars(FilterConfig()).items():
        if name not in ours:
            assert getattr(node.filter.config, name) == value, name

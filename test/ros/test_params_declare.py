"""Nodes declare their parameters from the specs: built without params files they run the
shipped values; descriptors carry the spec; run-time changes are checked and applied once."""
from __future__ import annotations

import importlib
import math

import pytest


from rclpy.parameter import Parameter  # noqa: E402

from bip_ros.params import NODES, MuscleSet  # noqa: E402

CLASSES = {'tracker_bridge': 'TrackerBridge', 'sim_partner': 'SimPartner', 'bip_node': 'BipNode',
           'smoother': 'Smoother', 'pam_driver': 'PamDriver', 'sim_plant': 'SimPlant',
           'recorder': 'Recorder', 'replayer': 'Replayer'}
#: overrides a node needs to start in a test (a free UDP port)
NEEDS = {'tracker_bridge': {'udp_port': 0}, 'pam_driver': {'backend': 'internal'}}


@pytest.fixture(scope='module', autouse=True)
def ros(ros_context):
    yield


def _make(node: str, **params):
    cls = getattr(importlib.import_module(f'bip_ros.ros.nodes.{node}'), CLASSES[node])
    overrides = [Parameter(k, value=v) for k, v in {**NEEDS.get(node, {}), **params}.items()]
    from bip_ros.ros.runtime import bring_up
    n = cls(parameter_overrides=overrides) if overrides else cls()
    bring_up(n)                  # lifecycle nodes with autostart: active, as run() does
    return n


def _close(n) -> None:
    if hasattr(n, 'close'):
        n.close()
    n.destroy_node()


@pytest.fixture
def made():
    nodes = []

    def make(node, **params):
        n = _make(node, **params)
        nodes.append(n)
        return n
    yield make
    for n in nodes:
        _close(n)


def _value(n, name):
    v = n.get_parameter(name).value
    return v if isinstance(v, (str, bool, int, float)) else list(v)


@pytest.mark.parametrize('node', list(CLASSES))
def test_a_node_built_without_files_runs_the_spec_defaults(made, node):
    n = made(node)
    spec = NODES[node]
    ms = MuscleSet.load()
    muscles = {'muscle_names': list(ms.names), 'min_pressure_pa': list(ms.min_pa),
               'max_pressure_pa': list(ms.max_pa), 'rest_pressure_pa': list(ms.rest_pa),
               'max_rate_pa_per_s': list(ms.max_rate_pa_s)}
    for p in spec:
        want = NEEDS.get(node, {}).get(p.name, muscles.get(p.name, p.python_default()))
        assert _value(n, p.name) == want, f'{node}.{p.name}'
        assert n.p[p.name] == want
    declared = set(n._parameters) - {'use_sim_time', 'start_type_description_service'}
    assert declared == set(spec.names)


def test_descriptors_carry_description_unit_range_read_only_and_constraints(made):
    n = made('pam_driver')
    d = n.describe_parameter('state_timeout_s')
    assert '[s]' in d.description and not d.read_only
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == \
        (0.005, 10.0)
    d = n.describe_parameter('backend')
    assert d.read_only and 'one of sim, internal, hardware' in d.additional_constraints
    assert 'one entry per muscle' in n.describe_parameter('max_pressure_pa') \
        .additional_constraints
    t = made('tracker_bridge')
    d = t.describe_parameter('udp_port')
    assert (d.integer_range[0].from_value, d.integer_range[0].to_value) == (0, 65535)


def test_run_time_changes_are_checked_once_and_dynamic_ones_applied(made, tmp_path,
                                                                    monkeypatch):
    from bip_ros.control.operator import write_token
    monkeypatch.setenv('XDG_RUNTIME_DIR', str(tmp_path))
    n = made('pam_driver')
    write_token(n.token_path())     # the driver's safety parameters are operator actions
    ok = n.set_parameters([Parameter('kp', value=2.0), Parameter('state_timeout_s', value=0.2)])
    assert all(r.successful for r in ok)
    assert float(n.pid.kp[0]) == 2.0 and n.supervisor.measured.timeout_s == 0.2
    assert n.p['kp'] == 2.0
    for prm, needle in ((Parameter('rate_hz', value=100.0), 'read-only'),
                        (Parameter('kd', value=-1.0), 'out of range'),
                        (Parameter('kd', value=math.nan), ''),
                        (Parameter('kd', value=1), 'type')):
        res = n.set_parameters([prm])[0]
        assert not res.successful and needle in res.reason, res.reason
    assert n.p['kd'] == NODES['pam_driver']['kd'].default
    assert float(n.pid.kd[0]) == NODES['pam_driver']['kd'].default


def test_choices_and_cross_checks_refuse_with_the_specs_reason(made):
    t = made('tracker_bridge')
    res = t.set_parameters([Parameter('body_selection', value='tallest')])[0]
    assert not res.successful and 'one of nearest, first, id' in res.reason
    assert t.set_parameters([Parameter('body_selection', value='first')])[0].successful
    assert t.body_selection == 'first'
    s = made('smoother')
    res = s.set_parameters([Parameter('beta', value=3.5)])[0]
    assert not res.successful and "'alpha'/'beta'" in res.reason and s.ab.beta == 0.2
    assert s.set_parameters([Parameter('beta', value=0.3)])[0].successful and s.ab.beta == 0.3


def test_writable_non_dynamic_values_are_kept_for_the_next_configure(made):
    b = made('bip_node')
    assert b.set_parameters([Parameter('max_age_s', value=0.4)])[0].successful
    assert b.p['max_age_s'] == 0.4
    assert b.set_parameters([Parameter('publish_rate_hz', value=5.0)])[0].successful
    assert b.pub_timer.timer_period_ns == int(1e9 / 5.0)


def test_a_bad_start_up_value_is_one_startup_error_naming_the_parameter():
    from bip_ros.ros.runtime import StartupError
    for node, params, needle in (('pam_driver', {'backend': 'warp'}, "'backend'"),
                                 ('smoother', {'beta': 3.9}, "'alpha'/'beta'"),
                                 ('bip_node', {'workspace_min_xyz': [0.0]}, '3 entries'),
                                 ('sim_partner', {'speed': 'sprint'}, "'speed'")):
        with pytest.raises(StartupError) as exc:
            _make(node, **params)
        assert needle in str(exc.value) and '\n' not in str(exc.value)

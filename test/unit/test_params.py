"""The parameter specs: the only home of defaults, the shipped files agree with them, the
checker refuses bad files with one line, and the docs table is generated from them."""
from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from bip_ros import paths
from bip_ros.params import (MUSCLES, NODES, ConfigError, NodeSpec, ParamSpec, check_file,
                            load_node, load_params, node_spec, read_param_file, shipped_files,
                            validate)
from bip_ros.params import docs
from bip_ros.params.check import main as check_main
from bip_ros.params.loader import section_node

ROOT = Path(__file__).resolve().parents[2]
CONFIG_FILES = sorted((ROOT / 'config').glob('*.yaml'))


def _write(tmp_path: Path, doc: dict | str, name: str = 'p.yaml') -> Path:
    path = tmp_path / name
    path.write_text(doc if isinstance(doc, str) else yaml.safe_dump(doc))
    return path


# ---------------------------------------------------------------- the shipped files
def test_every_node_has_a_spec_and_a_shipped_file():
    assert set(NODES) == {'tracker_bridge', 'sim_partner', 'bip_node', 'smoother',
                          'pam_driver', 'sim_plant', 'recorder', 'replayer',
                          'trajectory_player'}
    for node in NODES:
        assert paths.config_path(node).is_file(), node
    names = {p.stem for p in CONFIG_FILES}
    assert names == set(NODES) | {'muscles', 'plant'}


@pytest.mark.parametrize('path', CONFIG_FILES, ids=lambda p: p.name)
def test_shipped_file_sets_only_declared_parameters_of_the_right_type_in_range(path):
    sections = check_file(path)          # raises ConfigError naming file/node/key otherwise
    assert sections


@pytest.mark.parametrize('path', CONFIG_FILES, ids=lambda p: p.name)
def test_shipped_values_equal_the_spec_defaults(path):
    """So a node built without the files (the in-process tests) runs the shipped values."""
    for key, values in read_param_file(path).items():
        if key == '/**':
            continue                     # the muscle set: a data file, no spec default
        spec = node_spec(section_node(key))
        for name, value in values.items():
            default = spec[name].default
            want = list(default) if isinstance(default, tuple) else default
            assert value == want, f'{path.name}: {spec.node}.{name}: file {value!r} != ' \
                                  f'spec default {want!r}'


def test_muscles_yaml_is_the_only_wildcard_file_and_holds_the_muscle_set():
    for path in CONFIG_FILES:
        sections = read_param_file(path)
        assert ('/**' in sections) == (path.stem == 'muscles'), path.name
    keys = set(read_param_file(paths.config_path('muscles'))['/**'])
    muscle_params = {p.name for p in NODES['pam_driver'] if p.length == MUSCLES}
    assert keys == muscle_params


def test_load_node_without_files_beyond_the_shipped_ones_is_the_spec_defaults():
    for node, spec in NODES.items():
        assert load_node(node) == spec.defaults(), node
    assert [p.name for p in shipped_files('sim_plant')] == ['plant.yaml', 'sim_plant.yaml']


# ---------------------------------------------------------------- the checker
@pytest.mark.parametrize('doc, needles', [
    ({'pam_drivr': {'ros__parameters': {'kp': 1.0}}}, ["'pam_drivr'", 'no node']),
    ({'pam_driver': {'ros__parameters': {'kq': 1.0}}}, ['pam_driver', "'kq'", 'not declared']),
    ({'/**': {'ros__parameters': {'no_such_param': 1}}}, ['/**', "'no_such_param'"]),
    ('pam_driver:\n  ros__parameters:\n    kp: abc\n', ['pam_driver', "'kp'", 'expected float',
                                                      "str 'abc'"]),
    ('pam_driver:\n  ros__parameters:\n    kp: "2.0"\n', ['pam_driver', "'kp'",
                                                         'expected float', "str '2.0'"]),
    ('pam_driver:\n  ros__parameters:\n    kp: 2\n', ["'kp'", 'expected float, got int',
                                                    'decimal point']),
    ('pam_driver:\n  ros__parameters:\n    rate_hz: 5.0\n', ["'rate_hz'", '>= 10']),
    ('pam_driver:\n  ros__parameters:\n    kp: -1.0\n', ["'kp'", '>= 0']),
    ('pam_driver:\n  ros__parameters:\n    backend: warp\n', ["'backend'", 'one of sim']),
    ('pam_driver:\n  ros__parameters:\n    kp: .nan\n', ["'kp'", 'finite']),
    ('bip_node:\n  ros__parameters:\n    workspace_min_xyz: [0.0, 1.0]\n',
     ["'workspace_min_xyz'", '3 entries']),
    ('bip_node:\n  ros__parameters:\n    workspace_min_xyz: [0, 1, 2]\n',
     ["'workspace_min_xyz'", 'entry 0', 'expected float']),
    ('tracker_bridge:\n  ros__parameters:\n    udp_port: 70000\n', ["'udp_port'", '<= 65535']),
    ('tracker_bridge:\n  ros__parameters:\n    body_id: true\n', ["'body_id'", 'got bool']),
    ('/**:\n  ros__parameters:\n    muscle_names: [a, b]\n    rest_pressure_pa: [1.0]\n',
     ["'rest_pressure_pa'", '2 entries (one per muscle)']),
    ('pam_driver:\n  kp: 1.0\n', ['ros__parameters']),
    ('pam_driver: [\n', ['not valid YAML']),
])
def test_checker_refuses_with_one_line_naming_file_node_and_key(tmp_path, doc, needles):
    path = _write(tmp_path, doc)
    with pytest.raises(ConfigError) as exc:
        check_file(path)
    msg = str(exc.value)
    assert '\n' not in msg and msg.startswith(str(path)), msg
    for needle in needles:
        assert needle in msg, msg


def test_checker_accepts_namespaced_sections_and_node_overrides(tmp_path):
    path = _write(tmp_path, {'/robot/pam_driver': {'ros__parameters': {'kp': 2.0}},
                             'smoother': {'ros__parameters': {'alpha': 0.3}}})
    assert set(check_file(path)) == {'/robot/pam_driver', 'smoother'}


def test_check_cli_prints_one_line_per_file_and_exits_1_on_a_bad_one(tmp_path, capsys):
    good = paths.config_path('pam_driver')
    bad = _write(tmp_path, 'pam_driver:\n  ros__parameters:\n    kp: abc\n')
    assert check_main([str(good)]) == 0
    assert check_main([str(good), str(bad)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'kp'" in err[0] and str(bad) in err[0]


# ---------------------------------------------------------------- load_node
def test_load_node_applies_a_file_over_the_defaults_then_overrides(tmp_path):
    path = _write(tmp_path, {'pam_driver': {'ros__parameters': {'kp': 2.5, 'ki': 10.0}},
                             'smoother': {'ros__parameters': {'alpha': 0.3}}})
    got = load_node('pam_driver', path, ki=11.0)
    assert got['kp'] == 2.5 and got['ki'] == 11.0
    assert got['kd'] == NODES['pam_driver']['kd'].default
    with pytest.raises(ConfigError, match="<overrides>: pam_driver: parameter 'kd'"):
        load_node('pam_driver', path, kd='x')
    with pytest.raises(KeyError, match='no parameter spec'):
        load_node('warp_drive')


def test_the_simulator_reads_its_values_through_the_specs(tmp_path):
    from bip_ros.control.pid import PidGains
    from bip_ros.sim.partner import PartnerConfig
    from bip_ros.sim.plant import PlantParams
    pd, sp, pa = (NODES[n].defaults() for n in ('pam_driver', 'sim_plant', 'sim_partner'))
    gains = PidGains.load()
    assert (gains.kp, gains.ki, gains.kd, gains.out_max, gains.rate_hz) == \
        (pd['kp'], pd['ki'], pd['kd'], pd['out_max'], pd['rate_hz'])
    plant = PlantParams.load()
    assert plant.dead_time_s == sp['dead_time_s'] and list(plant.tau_s) == sp['tau_s']
    assert PartnerConfig.load() == PartnerConfig.defaults()
    assert list(PartnerConfig.load().rest_hand_xyz) == pa['rest_hand_xyz']
    bad = _write(tmp_path, 'sim_plant:\n  ros__parameters:\n    dead_time_s: 2.0\n')
    with pytest.raises(ConfigError, match=f"{bad}: sim_plant: parameter 'dead_time_s'"):
        PlantParams.load(bad)


@pytest.mark.parametrize('module', ['control/pid.py', 'sim/plant.py', 'sim/partner.py'])
def test_core_modules_no_longer_read_yaml_themselves(module):
    src = (ROOT / 'bip_ros' / module).read_text()
    for needle in ('import yaml', 'load_params(', 'config_path('):
        assert needle not in src, f'{module} mentions {needle}'


def test_report_and_bip_node_share_one_phase_accel_noise():
    from bip_ros.sim.closed_loop import DEFAULT_PHASE_ACCEL_NOISE
    assert DEFAULT_PHASE_ACCEL_NOISE == NODES['bip_node']['phase_accel_noise'].default
    assert load_params(paths.config_path('bip_node'), 'bip_node')['phase_accel_noise'] == \
        DEFAULT_PHASE_ACCEL_NOISE


def test_constants_the_specs_repeat_from_upper_layers_agree():
    from bip_ros.io.tracker import AZURE_KINECT_HAND_RIGHT
    from bip_ros.sim.partner import SPEEDS
    assert NODES['tracker_bridge']['joint_index'].default == AZURE_KINECT_HAND_RIGHT
    assert NODES['sim_partner']['speed'].choices == SPEEDS


# ---------------------------------------------------------------- spec and validate
def _float(**kw) -> ParamSpec:
    return ParamSpec('x', 'float', kw.pop('default', 1.0), 'test', **kw)


@pytest.mark.parametrize('spec, value, reason', [
    (_float(), 1, 'expected float, got int'),
    (_float(), True, 'got bool'),
    (_float(), '1.0', "got str '1.0'"),
    (_float(), math.inf, 'finite'),
    (_float(lo=0.0, hi=2.0), 2.5, '<= 2'),
    (_float(lo=0.0, hi=2.0), -0.1, '>= 0'),
    (ParamSpec('n', 'int', 3, 't', lo=1), 0, '>= 1'),
    (ParamSpec('n', 'int', 3, 't'), 3.0, 'expected int'),
    (ParamSpec('s', 'str', 'a', 't', choices=('a', 'b')), 'c', 'one of a, b'),
    (ParamSpec('v', 'float[]', [1.0], 't'), [], 'empty'),
    (ParamSpec('v', 'float[]', [1.0], 't'), 1.0, 'expected a list'),
    (ParamSpec('v', 'float[]', [1.0, 2.0], 't', length=2), [1.0], '2 entries'),
    (ParamSpec('v', 'float[]', [1.0], 't', lo=0.0), [1.0, -1.0], 'entry 1'),
    (ParamSpec('v', 'str[]', ['a'], 't'), ['a', 1], 'entry 1: expected str'),
])
def test_validate_refuses_with_a_reason(spec, value, reason):
    got = validate(spec, value)
    assert got is not None and reason in got, got


def test_validate_accepts_the_inclusive_bounds_and_muscle_lengths():
    spec = _float(lo=0.0, hi=2.0)
    assert validate(spec, 0.0) is None and validate(spec, 2.0) is None
    m = ParamSpec('m', 'float[]', None, 't', length=MUSCLES)
    assert validate(m, [1.0, 2.0]) is None                 # length unknown: not checked
    assert validate(m, [1.0, 2.0], n_muscles=2) is None
    assert '3 entries' in validate(m, [1.0, 2.0], n_muscles=3)


def test_a_spec_refuses_a_default_it_would_refuse_as_a_value():
    with pytest.raises(ValueError, match='default'):
        _float(default=5.0, hi=2.0)
    with pytest.raises(ValueError, match='read-only'):
        _float(read_only=True, dynamic=True)
    with pytest.raises(ValueError, match='type'):
        ParamSpec('x', 'double', 1.0, 't')
    with pytest.raises(ValueError, match='twice'):
        NodeSpec('n', (_float(), _float()))


def test_spec_lookup_and_defaults():
    spec = NODES['pam_driver']
    assert 'kp' in spec and 'kq' not in spec and spec['kp'].dynamic
    with pytest.raises(KeyError, match='kq'):
        spec['kq']
    assert 'muscle_names' not in spec.defaults()       # from config/muscles.yaml
    assert node_spec('/robot/pam_driver') is spec


# ---------------------------------------------------------------- docs
def test_parameter_docs_are_current():
    """docs/PARAMETERS.md is generated: python -m bip_ros.params.docs."""
    assert docs.docs_path().read_text() == docs.render()


def test_parameter_docs_list_every_parameter(tmp_path):
    text = docs.render()
    for spec in NODES.values():
        assert f'## {spec.node}' in text
        for p in spec:
            assert f'`{p.name}`' in text
    out = tmp_path / 'P.md'
    out.write_text('stale\n')
    assert docs.main(['--check', '--out', str(out)]) == 1
    assert docs.main(['--out', str(out)]) == 0 and docs.main(['--check', '--out', str(out)]) == 0

"""Parameter files: merging sections, and rejecting bad muscle sets with a useful message."""
from pathlib import Path

import numpy as np
import pytest
import yaml

from bip_ros.params import ConfigError, MuscleSet, load_params
from bip_ros.paths import config_path


def _write(tmp_path: Path, params: dict) -> Path:
    path = tmp_path / 'muscles.yaml'
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': params}}))
    return path


def _good() -> dict:
    return load_params(config_path('muscles'))


def test_bundled_muscle_set_has_27_unique_muscles_within_limits():
    ms = MuscleSet.load()
    assert ms.n == 27 and len(set(ms.names)) == 27
    assert np.all(ms.min_pa <= ms.rest_pa) and np.all(ms.rest_pa <= ms.max_pa)


def test_node_section_overrides_wildcard(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': {'a': 1, 'b': 2}},
                                    '/pam_driver': {'ros__parameters': {'b': 3}}}))
    assert load_params(path, 'pam_driver') == {'a': 1, 'b': 3}
    assert load_params(path) == {'a': 1, 'b': 2}


@pytest.mark.parametrize('field, mutate', [
    ('muscle_names', lambda p: p.update(muscle_names=p['muscle_names'][:-1] + ['biceps_long'])),
    ('muscle_names', lambda p: p.pop('muscle_names')),
    ('max_pressure_pa', lambda p: p.update(max_pressure_pa=p['max_pressure_pa'][:-1])),
    ('rest_pressure_pa', lambda p: p['rest_pressure_pa'].__setitem__(3, 9e6)),
    ('min_pressure_pa', lambda p: p['min_pressure_pa'].__setitem__(0, 'low')),
    ('max_rate_pa_per_s', lambda p: p['max_rate_pa_per_s'].__setitem__(0, float('nan'))),
    ('max_rate_pa_per_s', lambda p: p.pop('max_rate_pa_per_s')),
])
def test_bad_muscle_file_is_rejected_naming_file_and_field(tmp_path, field, mutate):
    params = _good()
    mutate(params)
    path = _write(tmp_path, params)
    with pytest.raises(ConfigError) as exc:
        MuscleSet.load(path)
    msg = str(exc.value)
    assert field in msg and str(path) in msg and '\n' not in msg


def test_unreadable_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match='cannot read'):
        MuscleSet.load(tmp_path / 'missing.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**: [unclosed')
    with pytest.raises(ConfigError, match='not valid YAML'):
        MuscleSet.load(bad)


# ---------------------------------------------------------------- through the node specs
def test_muscle_file_passes_the_checker_and_a_short_list_is_refused_naming_the_key(tmp_path):
    from bip_ros.params import check_file
    assert set(check_file(config_path('muscles'))) == {'/**'}
    params = _good()
    params['max_rate_pa_per_s'] = params['max_rate_pa_per_s'][:-1]
    path = _write(tmp_path, params)
    with pytest.raises(ConfigError, match=r"'max_rate_pa_per_s': must have 27 entries"):
        check_file(path)


def test_partner_and_plant_files_override_only_what_they_set(tmp_path):
    from bip_ros.sim.partner import PartnerConfig
    from bip_ros.sim.plant import PlantParams
    path = tmp_path / 'sim.yaml'
    path.write_text(yaml.safe_dump({
        'sim_partner': {'ros__parameters': {'rest_hand_xyz': [0.8, -0.2, -0.3]}},
        'sim_plant': {'ros__parameters': {'dead_time_s': 0.02}}}))
    cfg, shipped = PartnerConfig.load(path), PartnerConfig.load()
    assert cfg.rest_hand_xyz == (0.8, -0.2, -0.3)
    assert cfg.lead_goal_min_xyz == shipped.lead_goal_min_xyz
    plant = PlantParams.load(path)
    assert plant.dead_time_s == 0.02 and plant.tau_s == PlantParams.load().tau_s
    assert PlantParams.load(path, seed=3).seed == 3


def test_pid_gains_take_per_muscle_overrides_and_refuse_non_finite_ones():
    from bip_ros.control.pid import PidGains
    gains = PidGains.load(kp=(1.0, 2.0))
    assert gains.kp == (1.0, 2.0) and gains.ki == PidGains.load().ki
    with pytest.raises(ConfigError, match="'kd' must be finite"):
        PidGains.load(kd=float('nan'))
    with pytest.raises(ConfigError, match='missing'):
        PidGains.from_params({'kp': 1.0})


def test_a_section_without_ros__parameters_is_refused(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('pam_driver:\n  kp: 1.0\n')
    with pytest.raises(ConfigError, match="section 'pam_driver' must hold a ros__parameters"):
        load_params(path, 'pam_driver')

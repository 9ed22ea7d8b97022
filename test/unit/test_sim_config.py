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

"""The report's recognition section: numbers, figure and markdown from a small library."""
import json

import numpy as np
import pytest

from bip_ros.core.library import PrimitiveLibrary
from bip_ros.core.model import BipModel
from bip_ros.experiment.recognition import (FRACTIONS, recognition_markdown,
                                            recognition_section)
from bip_ros.sim.partner import PartnerConfig, lead_goal
from bip_ros.sim.repertoire import INTERACTIONS


def _reach(start, end, n_rest, n_move, n_hold, rng):
    s = np.linspace(0.0, 1.0, n_move)
    s = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
    hand = np.vstack([np.repeat(start[None], n_rest, 0), start + s[:, None] * (end - start),
                      np.repeat(end[None], n_hold, 0)])
    return hand + 0.002 * rng.standard_normal(hand.shape)


@pytest.fixture(scope='module')
def model_path(tmp_path_factory):
    """Straight demonstrations of every simulated interaction (hand + one controlled DoF)."""
    cfg = PartnerConfig.defaults()
    rng = np.random.default_rng(0)
    models = {}
    for name in INTERACTIONS:
        demos = []
        for _ in range(12):
            start = np.asarray(cfg.rest_hand_xyz) + 0.02 * rng.standard_normal(3)
            hand = _reach(start, lead_goal(cfg, rng, name), 20, int(rng.integers(30, 90)), 40,
                          rng)
            demos.append(np.column_stack([hand, hand[:, 2] + 1.0]))
        models[name] = BipModel.train(demos, slice(0, 3), n_basis=10, sample_rate_hz=30.0)
    path = tmp_path_factory.mktemp('lib') / 'lib.npz'
    PrimitiveLibrary.of(models).save(path)
    return path


def test_section_numbers_figure_and_markdown(tmp_path, model_path):
    sec = recognition_section(tmp_path, model_path, seed=100, n_partners=2)
    n = len(INTERACTIONS) * 2 * 3
    assert sec['n_trials'] == n and sec['names'] == list(INTERACTIONS)
    conf = np.asarray(sec['confusion'])
    assert conf.shape == (3, 4) and conf.sum() == n and (conf.sum(1) == 2 * 3).all()
    acc = np.asarray(sec['accuracy'])
    assert acc.shape == (len(FRACTIONS),) and np.all((acc >= 0) & (acc <= 1))
    assert acc[-1] >= 0.9                       # distinct end points: right by the end
    committed = np.asarray(sec['committed'])
    assert np.all(np.diff(committed) >= 0)      # a commit is never undone
    assert sec['wrong_commits'] == pytest.approx(
        (conf[:, :3].sum() - np.trace(conf[:, :3])) / n)
    assert (tmp_path / sec['figure']).stat().st_size > 1000
    json.dumps(sec)                             # goes into report.json as is
    md = '\n'.join(recognition_markdown(sec))
    assert '## Recognition of interactions' in md and f'![recognition]({sec["figure"]})' in md
    for name in INTERACTIONS:
        assert f'| {name} | ' in md
    assert recognition_markdown(None) == []


def test_section_needs_several_primitives(tmp_path, model_path):
    lib = PrimitiveLibrary.load(model_path)
    one = tmp_path / 'one.npz'
    PrimitiveLibrary.of({'handshake': lib.first}).save(one)
    with pytest.raises(ValueError, match='several primitives'):
        recognition_section(tmp_path, one)

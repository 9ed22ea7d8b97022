"""End to end on simulated data: trained on 108 demonstrations, BIP beats the prior mean and a
robot that stays at rest on held-out partners."""
import numpy as np
import pytest

from bip_ros.sim.heldout import heldout_recordings, learnability_table
from bip_ros.sim.protocol import Simulator

#: BIP's RMSE must be below this fraction of the at-rest RMSE (constant rest pressure) of the
#: same partners. Measured on seed 0: 0.49-0.59 (worst: slow partners at 50 %). The prior mean
#: scores 0.87 and the robot at rest 1.0, so both fail it; 0.7 leaves the measured worst a
#: margin of ~0.1 (numerics are deterministic, so the margin is for model or simulator changes).
PREDICTION_VS_REST = 0.7


@pytest.fixture(scope='module')
def table():
    return learnability_table(seed=0, n_people=1)


@pytest.fixture(scope='module')
def at_rest():
    """``{speed: {rmse_c: mean RMSE}}`` of predicting the rest pressure throughout, on the same
    held-out partners as ``table`` and by the checkpoint convention of ``prior_rmse``."""
    sim = Simulator.load(0)
    rest = np.asarray(sim.muscles.rest_pa, float)
    rows: dict[str, dict[str, list[float]]] = {}
    for rec in heldout_recordings(sim, 0, 1):
        pressures = rec.to_array()[:, 3:]
        T = pressures.shape[0]
        row = rows.setdefault(rec.info['speed'], {})
        for c in (50, 75):
            n = int(np.ceil(c / 100 * T - 1e-9))
            row.setdefault(f'rmse_{c}', []).append(np.sqrt(np.mean((pressures[n:] - rest) ** 2)))
        row.setdefault('rmse_100', []).append(np.sqrt(np.mean((pressures[-1] - rest) ** 2)))
    return {sp: {k: float(np.mean(v)) for k, v in row.items()} for sp, row in rows.items()}


@pytest.mark.parametrize('speed', ['fast', 'normal', 'slow'])
def test_model_predicts_heldout_partners_better_than_the_prior(table, speed):
    row = table[speed]
    for c in (50, 75, 100):
        bip, prior = row[f'rmse_{c}']
        assert bip < 0.85 * prior, (speed, c, bip, prior)


@pytest.mark.parametrize('speed', ['fast', 'normal', 'slow'])
def test_model_predicts_heldout_partners_better_than_a_robot_at_rest(table, at_rest, speed):
    for c in (50, 75, 100):
        bip, _ = table[speed][f'rmse_{c}']
        rest = at_rest[speed][f'rmse_{c}']
        assert bip < PREDICTION_VS_REST * rest, (speed, c, bip, rest)


def test_phase_is_tracked_for_normal_and_fast_partners(table):
    assert table['normal']['phase_error_end'][0] < 0.25
    assert table['fast']['phase_error_end'][0] < 0.1

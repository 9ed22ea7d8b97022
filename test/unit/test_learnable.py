"""End to end on simulated data: trained on 108 demonstrations, BIP beats the prior mean."""
import pytest

from bip_ros.sim.heldout import learnability_table


@pytest.fixture(scope='module')
def table():
    return learnability_table(seed=0, n_people=1)


@pytest.mark.parametrize('speed', ['fast', 'normal', 'slow'])
def test_model_predicts_heldout_partners_better_than_the_prior(table, speed):
    row = table[speed]
    for c in (50, 75, 100):
        bip, prior = row[f'rmse_{c}']
        assert bip < 0.85 * prior, (speed, c, bip, prior)


def test_phase_is_tracked_for_normal_and_fast_partners(table):
    assert table['normal']['phase_error_end'][0] < 0.25
    assert table['fast']['phase_error_end'][0] < 0.1

"""Files (issue 10 item 7): ``bip-ros train`` refuses a bag whose data lie outside the muscle
set's physical range, with one line naming the bag, the topic and the value."""
from __future__ import annotations

import numpy as np
import pytest

from bip_ros.cli.main import main
from bip_ros.io.bags import write_recording
from bip_ros.io.demonstrations import InputError, check_physical, load_inputs
from bip_ros.io.recording import Recording
from bip_ros.params import MuscleSet

MUSCLES = MuscleSet.load()


def recording(seed=0, state_scale=1.0, hand_offset=0.0) -> Recording:
    rng = np.random.default_rng(seed)
    n = MUSCLES.n
    t_hand, t_state = np.arange(60) / 30.0, np.arange(200) / 100.0
    state = rng.uniform(MUSCLES.min_pa, MUSCLES.max_pa, (200, n)) * state_scale
    return Recording(hand_t=t_hand, hand=rng.normal(0.3, 0.1, (60, 3)) + hand_offset,
                     reference_t=t_state[::10], reference=state[::10], state_t=t_state,
                     state=state, muscle_names=list(MUSCLES.names), info={'participant': 'P1'})


@pytest.mark.parametrize('what,kw,needle', [
    ('pressure', dict(state_scale=1e12 / 6e5), '/pam/state'),
    ('hand', dict(hand_offset=1e6), '/human/right_hand'),
])
def test_train_refuses_a_bag_outside_the_physical_range(tmp_path, capsys, what, kw, needle):
    good = write_recording(tmp_path / 'bags' / 'good', recording(0))
    bad = write_recording(tmp_path / 'bags' / 'bad', recording(1, **kw))
    load_inputs([str(good)], None, 30.0)            # the good one loads
    out = tmp_path / 'model.npz'
    code = main(['train', str(good), str(bad), '--out', str(out), '--quiet'])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert str(bad) in err[0] and needle in err[0] and 'physical range' in err[0], err[0]
    assert not out.exists()


def test_check_physical_accepts_the_margin_and_refuses_nan():
    names = ['hand_x', 'hand_y', 'hand_z'] + list(MUSCLES.names)
    data = np.zeros((5, len(names)))
    data[:, 3:] = MUSCLES.max_pa + 50000.0              # overshoot within the margin
    check_physical(data, names, 'b', '/pam/state', MUSCLES)
    data[2, 7] = np.nan
    with pytest.raises(InputError, match=f'{names[7]} = nan'):
        check_physical(data, names, 'b', '/pam/state', MUSCLES)

"""bip-ros simulate --interaction writes labelled bags, bip-ros train --label /
--labels-from-bags writes a library of primitives."""
import pytest

from bip_ros.cli.main import main
from bip_ros.core.library import PrimitiveLibrary
from bip_ros.io.bags import load_demonstration


@pytest.fixture(scope='module')
def labelled(tmp_path_factory):
    out = tmp_path_factory.mktemp('sim')
    assert main(['simulate', '--out', str(out), '--interaction', 'fist_bump',
                 '--interaction', 'high_five', '--trajectories', '2', '--participants', '2',
                 '--repetitions', '1', '--duration', '4', '--quiet']) == 0
    return out


def test_simulate_writes_one_labelled_folder_per_interaction(labelled):
    assert sorted(p.name for p in labelled.iterdir()) == ['fist_bump', 'high_five']
    for name in ('fist_bump', 'high_five'):
        bags = sorted((labelled / name).iterdir())
        assert len(bags) == 4
        _, _, info = load_demonstration(bags[0])
        assert info['interaction'] == name


@pytest.mark.parametrize('how', ['label', 'custom_data'])
def test_train_writes_a_library_with_one_primitive_per_label(labelled, tmp_path, how):
    out = tmp_path / 'lib.npz'
    args = (['--label', 'bump', str(labelled / 'fist_bump'), '--label', 'five',
             str(labelled / 'high_five')] if how == 'label'
            else ['--labels-from-bags', str(labelled / 'high_five'), str(labelled / 'fist_bump')])
    assert main(['train', *args, '--out', str(out), '--n-basis', '6', '--quiet']) == 0
    lib = PrimitiveLibrary.load(out)
    assert lib.names == (['bump', 'five'] if how == 'label' else ['high_five', 'fist_bump'])
    assert all(m.n_demos == 4 for m in lib.models)
    assert all(m.noise_tuning for m in lib.models)          # each tuned on its own
    assert lib.models[0].mean_w.tolist() != lib.models[1].mean_w.tolist()


def test_bad_labelled_usage_is_one_line_exit_2(labelled, tmp_path, capsys):
    assert main(['simulate', '--out', str(tmp_path / 'x'), '--interaction', 'wave']) == 2
    assert main(['train', str(labelled / 'fist_bump'), '--label', 'a', str(labelled),
                 '--out', str(tmp_path / 'm.npz')]) == 2


def test_handshake_interaction_sequence_sets_the_partners_sequence_and_repeat():
    from bip_ros.cli.handshake import partner_params
    from bip_ros.cli.main import build_parser
    parse = build_parser().parse_args
    args = parse(['handshake', '--interaction-sequence', 'fist_bump, high_five,handshake'])
    assert partner_params(args) == {'interaction_sequence': ['fist_bump', 'high_five',
                                                             'handshake'],
                                    'repeat_after_s': 2.0}
    args = parse(['handshake', '--interaction-sequence', 'high_five', '--repeat-after', '5'])
    assert partner_params(args)['repeat_after_s'] == 5.0
    assert partner_params(parse(['handshake'])) == {}


@pytest.mark.parametrize('argv', [['--interaction-sequence', 'fist_bump,wave'],
                                  ['--interaction-sequence', ','],
                                  ['--repeat-after', '-1'],
                                  ['--interaction-sequence', 'handshake', '--replay', '.']])
def test_handshake_bad_sequence_options_are_one_line_errors(argv, capsys):
    assert main(['handshake', *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('bip-ros: error:')

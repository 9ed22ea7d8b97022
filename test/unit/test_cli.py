"""`bip-ros train` / `evaluate` on CSV input, and their one-line errors."""
import json

import numpy as np
import pytest

from bip_ros.cli import main
from bip_ros.core.model import BipModel
from bip_ros.core.synthetic import write_csv_set


@pytest.fixture(scope='module')
def csv_set(tmp_path_factory):
    root = tmp_path_factory.mktemp('csv')
    write_csv_set(root, n_train=20, n_test=4, seed=5)
    return root


def test_train_then_evaluate_writes_a_model_and_metrics(csv_set, tmp_path, capsys):
    model_path = tmp_path / 'model'
    assert main(['train', str(csv_set / 'train'), '--observed-columns', '0:2', '--n-basis', '8',
                 '--out', str(model_path), '--quiet']) == 0
    assert model_path.is_file()                         # exactly the path given
    model = BipModel.load(model_path)
    assert model.n_demos == 20 and model.observed_idx.tolist() == [0, 1]
    out = tmp_path / 'eval.json'
    assert main(['evaluate', '--model', str(model_path), str(csv_set / 'test'),
                 '--json', str(out), '--quiet']) == 0
    report = json.loads(out.read_text())
    assert len(report['inputs']) == 4
    agg = report['aggregate']
    for key in ('rmse_25', 'rmse_50', 'rmse_75', 'rmse_100', 'phase_error_end',
                'update_ms_mean', 'update_ms_p99'):
        assert key in agg and np.isfinite(agg[key])
    assert agg['phase_error_end'] < 0.15
    # learned: well below the spread of the controlled signals across the test demos
    test = np.concatenate([np.loadtxt(p, delimiter=',') for p in (csv_set / 'test').glob('*.csv')])
    assert agg['rmse_50'] < 0.5 * test[:, 2:].std()


def test_evaluate_at_a_prediction_rate(csv_set, tmp_path):
    model_path = tmp_path / 'm'
    main(['train', str(csv_set / 'train'), '--observed-columns', '0:2', '--out', str(model_path),
          '--quiet'])
    demo = csv_set / 'test' / 'demo000.csv'
    got = {}
    for rate in (None, '3'):
        out = tmp_path / f'e{rate}.json'
        assert main(['evaluate', '--model', str(model_path), str(demo), '--json', str(out),
                     '--quiet', *(['--rate-hz', rate] if rate else [])]) == 0
        got[rate] = json.loads(out.read_text())['inputs'][0]
    # the prediction rate only changes which roll-outs are timed, never the scores
    for key in ('rmse_25', 'rmse_50', 'rmse_75', 'rmse_100', 'phase_end', 'n_samples'):
        assert got['3'][key] == pytest.approx(got[None][key], rel=1e-9), key
    # and the scores are those of a model that learned: the end is predicted well within
    # the spread of the controlled signals
    data = np.loadtxt(demo, delimiter=',')
    assert got['3']['rmse_100'] < 0.5 * data[:, 2:].std()
    assert 0 < got['3']['update_ms_mean'] and np.isfinite(got['3']['update_ms_p99'])


@pytest.mark.parametrize('content, args, message', [
    (None, ['--observed-columns', '0:1'], 'no such file'),
    ('', ['--observed-columns', '0:1'], 'in.csv: no data (empty file)'),
    ('1,2\n3\n', ['--observed-columns', '0:1'], 'in.csv: line 2 has 1 columns, line 1 has 2'),
    ('1,nan\n3,4\n', ['--observed-columns', '0:1'], 'line 1 column 2: nan is not a finite'),
    ('1,2\n3,4\n5,6\n', ['--observed-columns', '0:5'], 'bound 5 out of range for 2 columns'),
    ('1,2\n3,4\n5,6\n', ['--observed-columns', '0:2'], 'leaves no controlled column'),
    ('1,2\n3,4\n5,6\n', [], 'observed-columns'),
])
def test_bad_csv_input_gets_one_line_and_exit_2(tmp_path, capsys, content, args, message):
    path = tmp_path / 'in.csv'
    if content is not None:
        path.write_text(content)
    code = main(['train', str(path), '--out', str(tmp_path / 'm'), '--quiet', *args])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.startswith('bip-ros: error: ') and '\n' not in err
    assert message in err
    assert not (tmp_path / 'm').exists()


def test_evaluate_refuses_a_corrupt_model(tmp_path, capsys, csv_set):
    bad = tmp_path / 'bad.npz'
    bad.write_bytes(b'nope')
    assert main(['evaluate', '--model', str(bad), str(csv_set / 'test'), '--json',
                 str(tmp_path / 'o.json')]) == 2
    assert 'not a bip_ros model file' in capsys.readouterr().err

"""The trajectory library (io/trajectory_library.py), ``bip-ros trajectories``, the playback
state machine (control/playback.py) and the collection graph's node list: the shipped example
is what the command makes from the simulator's end points, and it is the simulator's shape;
bad files give one line naming the trajectory, muscle and sample; the reference never moves
faster than the rate limit."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from bip_ros import paths
from bip_ros.cli.main import main
from bip_ros.control.playback import Playback
from bip_ros.graph.collection import CollectionOptions, collection_nodes
from bip_ros.io.trajectory_library import (LibraryError, TrajectoryLibrary, library_document,
                                           load_library, ramp_trajectory, save_library)
from bip_ros.params import MuscleSet
from bip_ros.params.nodes import node_spec

MUSCLES = MuscleSet.load()
REST = np.asarray(MUSCLES.rest_pa, float)
SHIPPED_END_POINTS = paths.share_dir() / 'config' / 'trajectories' / 'sim_training_end_points.yaml'


def _doc():
    """A library of one trajectory A: times 0, 1, 1.1, 3 s."""
    lib = TrajectoryLibrary(MUSCLES.names, (ramp_trajectory('A', REST, REST + 1000.0, 1.0, 0.1,
                                                            3.0),))
    return library_document(lib)


def _write(tmp_path, doc, name='lib.yaml'):
    path = tmp_path / name
    path.write_text(doc if isinstance(doc, str) else yaml.safe_dump(doc))
    return path


# ---------------------------------------------------------------- the shipped example
def test_shipped_library_is_what_the_command_makes_from_the_shipped_end_points(tmp_path):
    out = tmp_path / 'made.yaml'
    assert main(['trajectories', '--from-end-points', str(SHIPPED_END_POINTS),
                 '--out', str(out)]) == 0
    made = load_library(out, MUSCLES)
    shipped = load_library(paths.default_trajectory_library(), MUSCLES)
    assert made.ids == shipped.ids == [f'T{j:02d}' for j in range(1, 13)]
    for a, b in zip(made.trajectories, shipped.trajectories):
        assert a.description == b.description
        assert np.array_equal(a.times_s, b.times_s)
        assert np.allclose(a.pressures_pa, b.pressures_pa, atol=1.0), a.id


def test_shipped_library_is_the_simulators_training_shape():
    from bip_ros.sim import protocol
    doc = yaml.safe_load(SHIPPED_END_POINTS.read_text())
    xyz = np.array([e['hand_xyz_m'] for e in doc['end_points']])
    assert np.allclose(xyz, protocol.TRAINING_END_POINTS)
    lib = load_library(paths.default_trajectory_library(), MUSCLES)
    policies = protocol.training_trajectories(protocol.Simulator.load(0))
    assert len(policies) == len(lib)
    for pol, traj in zip(policies, lib.trajectories):
        for t in np.linspace(0.0, 10.0, 101):
            assert np.allclose(traj.at(t), pol(t), atol=0.1), (traj.id, t)
        assert np.abs(pol.end - REST).max() > 1000.0        # it does move


# ---------------------------------------------------------------- problems on load
@pytest.mark.parametrize('edit, needles', [
    (lambda d: d['trajectories'][0]['pressures_pa']['biceps_long'].__setitem__(2, 7e5),
     ["trajectory 'A'", "muscle 'biceps_long'", 'sample 2', 'above max_pressure_pa']),
    (lambda d: d['trajectories'][0]['pressures_pa']['anconeus'].__setitem__(0, -5.0),
     ["trajectory 'A'", "muscle 'anconeus'", 'sample 0', 'below min_pressure_pa']),
    (lambda d: d['trajectories'][0]['pressures_pa']['biceps_long'].__setitem__(2, 4e5),
     ["trajectory 'A'", "muscle 'biceps_long'", 'sample 2', 'max_rate_pa_per_s']),
    (lambda d: d['trajectories'][0]['pressures_pa'].pop('supinator'),
     ["trajectory 'A'", "muscle 'supinator'", 'missing']),
    (lambda d: d['trajectories'][0]['pressures_pa'].__setitem__('tail', [0.0] * 4),
     ["muscle 'tail'", 'not in the muscle set']),
    (lambda d: d['trajectories'][0]['pressures_pa']['biceps_long'].__setitem__(1, float('nan')),
     ["muscle 'biceps_long'", 'sample 1']),
    (lambda d: d['trajectories'][0]['pressures_pa']['biceps_long'].__setitem__(3, 'high'),
     ["muscle 'biceps_long'", 'sample 3', 'not a number']),
    (lambda d: d['trajectories'][0]['times_s'].__setitem__(2, 0.5),
     ["trajectory 'A'", 'sample 2', 'increase']),
    (lambda d: d['trajectories'][0].__setitem__('id', '../x'), ["'../x'", 'letters']),
    (lambda d: d['trajectories'].append(dict(d['trajectories'][0])), ["'A'", 'twice']),
    (lambda d: d.__setitem__('version', 2), ['version 2']),
])
def test_a_bad_library_is_one_line_naming_trajectory_muscle_and_sample(tmp_path, edit, needles):
    doc = _doc()
    edit(doc)
    path = _write(tmp_path, doc)
    with pytest.raises(LibraryError) as info:
        load_library(path, MUSCLES)
    line = str(info.value)
    assert '\n' not in line and line.startswith(str(path))
    for needle in needles:
        assert needle in line, line


def test_unreadable_or_not_yaml_is_one_line(tmp_path):
    with pytest.raises(LibraryError, match='cannot read'):
        load_library(tmp_path / 'none.yaml', MUSCLES)
    with pytest.raises(LibraryError, match='not valid YAML'):
        load_library(_write(tmp_path, 'a: [1, 2'), MUSCLES)


def test_save_then_load_round_trips(tmp_path):
    lib = TrajectoryLibrary(MUSCLES.names, (ramp_trajectory('A', REST, REST + 500.0),
                                            ramp_trajectory('B', REST, REST, 0.0, 2.0, 2.0)))
    got = load_library(save_library(lib, tmp_path / 'l.yaml', 'a header'), MUSCLES)
    assert got.ids == ['A', 'B'] and got.get('B').duration_s == 2.0
    assert np.allclose(got.get('A').at(2.5), REST + 250.0)
    with pytest.raises(LibraryError, match='unknown trajectory id'):
        got.get('C')


# ---------------------------------------------------------------- the command
def test_check_prints_one_line_per_problem_and_exits_2(tmp_path, capsys):
    doc = _doc()
    doc['trajectories'][0]['pressures_pa']['biceps_long'][2] = 7e5     # over max, too fast
    doc['trajectories'][0]['pressures_pa'].pop('supinator')
    path = _write(tmp_path, doc)
    assert main(['trajectories', '--check', str(path)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 3 and sum('supinator' in x for x in lines) == 1
    assert sum('biceps_long' in x and 'sample 2' in x for x in lines) == 2
    assert main(['trajectories', '--check', str(paths.default_trajectory_library())]) == 0
    assert '12 trajectories OK' in capsys.readouterr().out


def test_from_end_points_with_pressures_and_refusals(tmp_path, capsys):
    ends = {'format': 'bip_ros.end_points', 'version': 1, 'ramp_s': 2.0, 'duration_s': 5.0,
            'end_points': [{'id': 'X01', 'pressures_pa': {'biceps_long': 300000.0}}]}
    src, out = _write(tmp_path, ends, 'ends.yaml'), tmp_path / 'lib.yaml'
    assert main(['trajectories', '--from-end-points', str(src), '--out', str(out)]) == 0
    traj = load_library(out, MUSCLES).get('X01')
    j = MUSCLES.names.index('biceps_long')
    assert traj.at(3.0)[j] == pytest.approx(300000.0)
    assert np.allclose(np.delete(traj.at(3.0), j), np.delete(REST, j))   # the rest stay
    assert traj.duration_s == 5.0
    assert main(['trajectories', '--from-end-points', str(src), '--out', str(out)]) == 2
    assert 'exists already' in capsys.readouterr().err
    ends['end_points'][0]['pressures_pa']['biceps_long'] = 9e5
    _write(tmp_path, ends, 'ends.yaml')
    assert main(['trajectories', '--from-end-points', str(src), '--out',
                 str(tmp_path / 'x.yaml')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'X01'" in err[0] and 'biceps_long' in err[0]
    ends['end_points'][0]['pressures_pa'] = {'wing': 1.0}
    _write(tmp_path, ends, 'ends.yaml')
    assert main(['trajectories', '--from-end-points', str(src), '--out',
                 str(tmp_path / 'x.yaml')]) == 2
    assert "muscle 'wing'" in capsys.readouterr().err


# ---------------------------------------------------------------- playback
def _run(pb, seconds, dt, rng=None):
    out = [pb.output]
    for _ in range(int(round(seconds / dt))):
        step = dt if rng is None else float(rng.uniform(0.0, 3 * dt))
        out.append(pb.step(step))
    return np.array(out)


def test_playback_never_exceeds_the_rate_limit_and_glides_to_rest():
    j = MUSCLES.names.index('biceps_long')
    far = REST.copy()
    far[j] = MUSCLES.max_pa[j]
    far[0] = MUSCLES.min_pa[0]
    pb = Playback(MUSCLES, glide_to_rest_s=0.5, max_rate_fraction=0.5, max_dt_s=0.05)
    pb.play(ramp_trajectory('F', far, far, 0.0, 0.1, 1.0))        # a jump at t = 0
    assert pb.state == 'playing' and pb.busy
    with pytest.raises(RuntimeError, match='busy'):
        pb.play(ramp_trajectory('G', REST, REST))
    rng = np.random.default_rng(0)
    prev = pb.output
    for _ in range(3000):
        dt = float(rng.uniform(0.0, 0.08))
        out = pb.step(dt)
        allowed = 0.5 * MUSCLES.max_rate_pa_s * min(dt, 0.05)
        assert np.all(np.abs(out - prev) <= allowed + 1e-6)
        assert np.all(out >= MUSCLES.min_pa) and np.all(out <= MUSCLES.max_pa)
        prev = out
        if pb.state == 'done':
            break
    assert pb.state == 'done' and np.allclose(pb.output, REST) and pb.progress == 1.0
    assert pb.limiter.rate_hits > 0


def test_cancel_glides_from_where_it_is_at_least_glide_to_rest_s():
    j = MUSCLES.names.index('biceps_long')
    end = REST.copy()
    end[j] += 50000.0
    pb = Playback(MUSCLES, glide_to_rest_s=1.0)
    assert not pb.cancel()                                     # idle: nothing to cancel
    pb.play(ramp_trajectory('L', REST, end, 0.0, 0.2, 30.0))
    _run(pb, 0.5, 0.01)
    assert pb.output[j] == pytest.approx(end[j])
    assert pb.cancel() and pb.state == 'gliding'
    path = _run(pb, 2.0, 0.01)
    steps_to_rest = int(np.argmax(np.abs(path[:, j] - REST[j]) <= 1.0))
    assert steps_to_rest * 0.01 >= 1.0 - 0.011                  # not faster than asked
    assert np.all(np.diff(path[:, j]) <= 1e-9)                  # straight down
    assert pb.state == 'cancelled' and pb.progress < 0.1
    pb.play(ramp_trajectory('L', REST, end, 0.0, 0.2, 0.3))     # may play again
    pb.fault('e-stop')
    _run(pb, 2.0, 0.01)
    assert pb.state == 'fault' and pb.reason == 'e-stop' and np.allclose(pb.output, REST)


# ---------------------------------------------------------------- the collection graph
def test_collection_graph_has_one_reference_publisher_and_a_following_partner(tmp_path):
    nodes = {name: values for name, _, values in
             collection_nodes(CollectionOptions(out_dir=str(tmp_path)))}
    assert list(nodes) == ['sim_plant', 'pam_driver', 'trajectory_player', 'sim_partner',
                           'recorder']
    assert 'smoother' not in nodes and 'bip_node' not in nodes
    # one value rules the reference rate: the player's spec default, under the driver's
    # default flood guard with margin; the graph overrides neither
    assert 'rate_hz' not in nodes['trajectory_player']
    assert 'reference_max_rate_hz' not in nodes['pam_driver']
    assert node_spec('pam_driver')['reference_max_rate_hz'].default >= \
        2.0 * node_spec('trajectory_player')['rate_hz'].default
    assert nodes['sim_partner']['mode'] == 'follow'
    real = {name for name, _, _ in collection_nodes(CollectionOptions(
        backend='hardware', valve_io_class='a.b:C', partner='tracker'))}
    assert real == {'pam_driver', 'trajectory_player', 'tracker_bridge', 'recorder'}
    with pytest.raises(ValueError, match='valve_io_class'):
        collection_nodes(CollectionOptions(backend='hardware'))

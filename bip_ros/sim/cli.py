"""``bip-ros simulate``: write the paper's simulated demonstration and test bags.

- ``--set training``: 12 robot trajectories x 3 participants x 3 repetitions = 108 bags
  (open-loop robot, the human follows);
- ``--set test``: the static test set (trained + new participants, four speeds);
- ``--defaults``: the package's shipped data, regenerated deterministically: a few test bags
  under ``bags/`` and ``models/default_model.npz`` trained on the 108 training demonstrations
  (seed 0).

Nothing here imports rclpy.
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

#: test bags shipped in ``bags/`` by ``--defaults``: one per speed, a trained participant
DEFAULT_TEST_BAGS = 3


def add_parser(sub) -> None:
    p = sub.add_parser('simulate', help='write simulated demonstration/test bags',
                       description=__doc__.splitlines()[0])
    p.add_argument('--out', help='folder to write bags into (created; bags must not exist)')
    p.add_argument('--set', dest='which', choices=('training', 'test', 'all'), default='training',
                   help='which set to write (default training)')
    p.add_argument('--seed', type=int, default=0, help='seed of participants, robot and noise')
    p.add_argument('--participants', type=int, default=None, metavar='N',
                   help='training participants (default 3); for the test set, trained ones')
    p.add_argument('--new-participants', type=int, default=5, metavar='N',
                   help='new (untrained) participants in the test set (default 5)')
    p.add_argument('--repetitions', type=int, default=None, metavar='N',
                   help='repetitions per scenario (default 3 training, 2 test)')
    p.add_argument('--trajectories', type=int, default=12, metavar='N',
                   help='training robot trajectories (default 12)')
    p.add_argument('--duration', type=float, default=10.0, help='seconds per interaction')
    p.add_argument('--defaults', action='store_true',
                   help='regenerate the shipped bags/ and models/default_model.npz '
                        '(into --out, default: the package share directory)')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    p.set_defaults(func=cmd_simulate)


def _check(args) -> None:
    from bip_ros.cli import CliError
    for name in ('participants', 'repetitions'):
        v = getattr(args, name)
        if v is not None and v < 1:
            raise CliError(f'--{name} must be >= 1, got {v}')
    if args.new_participants < 0:
        raise CliError(f'--new-participants must be >= 0, got {args.new_participants}')
    if not 1 <= args.trajectories <= 12:
        raise CliError(f'--trajectories must lie in 1..12, got {args.trajectories}')
    if not (args.duration > 0 and args.duration < 600):
        raise CliError(f'--duration must lie in (0, 600) s, got {args.duration}')


def _name(info: dict, index: int) -> str:
    kind = info.get('kind', 'demo')
    parts = [kind, info.get('participant', ''), info.get('trajectory_id', ''),
             info.get('speed', ''), f'r{info.get("repetition", index)}']
    return '_'.join(p for p in parts if p)


def write_bags(recordings, out: Path, progress: bool) -> list[Path]:
    """One bag per recording under ``out``; refuses to overwrite (BagError)."""
    from bip_ros.io.bags import BagError, write_recording
    out.mkdir(parents=True, exist_ok=True)
    names = [_name(r.info, i) for i, r in enumerate(recordings)]
    clash = [n for n in names if (out / n).exists()]
    if clash:
        raise BagError(f'{out / clash[0]} exists already; not overwriting a bag')
    items = list(zip(names, recordings))
    if progress:
        from tqdm import tqdm
        items = tqdm(items, desc=f'writing {out}', unit='bag', file=sys.stderr, leave=False)
    written = []
    # a fixed origin makes the bags byte-reproducible (20 s apart, from 2024-01-01)
    origin = 1_704_067_200 * 10**9
    for i, (name, rec) in enumerate(items):
        written.append(write_recording(out / name, rec, start_time_ns=origin + i * 20 * 10**9))
    return written


def simulate_sets(which: str, seed: int = 0, participants: int | None = None,
                  new_participants: int = 5, repetitions: int | None = None,
                  trajectories: int = 12, duration_s: float = 10.0, progress: bool = False):
    """``{'training': [Recording...], 'test': [...]}`` for ``which`` in training/test/all."""
    from bip_ros.sim import protocol
    sim = protocol.Simulator.load(seed)
    out = {}
    if which in ('training', 'all'):
        out['training'] = protocol.training_set(
            seed, n_trajectories=trajectories, n_participants=participants or 3,
            n_repetitions=repetitions or 3, progress=progress, duration_s=duration_s, sim=sim)
    if which in ('test', 'all'):
        out['test'] = protocol.static_test_set(
            seed, n_trained=participants or 3, n_new=new_participants,
            n_repetitions=repetitions or 2, progress=progress, duration_s=duration_s, sim=sim)
    return out


def make_defaults(share: Path, seed: int = 0, progress: bool = False) -> tuple[list[Path], Path]:
    """Regenerate ``share/bags`` (a few test bags) and ``share/models/default_model.npz``."""
    from bip_ros.cli import main as cli_main
    from bip_ros.cli import CliError
    from bip_ros.sim import protocol
    bags_dir, model = share / 'bags', share / 'models' / 'default_model.npz'
    if bags_dir.exists() and any(bags_dir.iterdir()):
        raise CliError(f'{bags_dir} is not empty; remove it to regenerate the defaults')
    sim = protocol.Simulator.load(seed)
    tests = protocol.static_test_set(seed, n_trained=1, n_new=0, n_repetitions=1,
                                     progress=progress, sim=sim)
    chosen = [r for r in tests if r.info['speed'] != 'none'][:DEFAULT_TEST_BAGS]
    written = write_bags(chosen, bags_dir, progress)
    training = protocol.training_set(seed, progress=progress, sim=sim)
    model.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix='bip_ros_train_') as tmp:
        write_bags(training, Path(tmp) / 'training', progress)
        code = cli_main(['train', str(Path(tmp) / 'training'), '--out', str(model), '--quiet'])
        if code != 0:
            raise CliError('training the default model failed')
    return written, model


def cmd_simulate(args) -> int:
    from bip_ros.cli import CliError
    _check(args)
    progress = not args.quiet
    if args.defaults:
        from bip_ros import paths
        share = Path(args.out) if args.out else paths.share_dir()
        written, model = make_defaults(share, args.seed, progress)
        print(f'wrote {len(written)} bags under {share / "bags"} and {model} '
              f'({model.stat().st_size / 1e6:.2f} MB)')
        return 0
    if not args.out:
        raise CliError('--out DIR is required (or --defaults)')
    sets = simulate_sets(args.which, args.seed, args.participants, args.new_participants,
                         args.repetitions, args.trajectories, args.duration, progress)
    out = Path(args.out)
    total = 0
    for name, recs in sets.items():
        dest = out / name if args.which == 'all' else out
        total += len(write_bags(recs, dest, progress))
    print(f'wrote {total} bags under {out}')
    return 0

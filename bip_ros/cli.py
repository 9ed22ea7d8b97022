"""``bip-ros``: one console script with subcommands (INTERFACES.md, Command line).

Every subcommand exits 0 on success and 2 with a one-line ``bip-ros: error: ...`` on bad
input. Subcommands that need heavier modules import them only when they run.
"""
from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from bip_ros.paths import natural_key

CSV_RATE_HZ = 30.0


class CliError(Exception):
    """A bad input that ends the command with a one-line message."""


@dataclass
class Sequence_:
    """One input file or bag, as an array in DoF order."""

    source: str
    data: np.ndarray
    dof_names: list[str]
    units: list[str]
    observed_idx: np.ndarray
    rate_hz: float
    info: dict


# ---------------------------------------------------------------------- inputs
def _csv_folder(path: Path) -> list[Path]:
    """CSV files directly in ``path`` (natural order), or [] if it holds none."""
    return sorted((p for p in path.glob('*.csv') if p.is_file()), key=natural_key)


def load_inputs(inputs: Sequence[str], observed_columns: str | None, rate_hz: float,
                controlled_topic: str = '/pam/state', progress: bool = False) -> list[Sequence_]:
    """CSV files (``observed_columns`` names the observed DoFs) and bag directories/folders."""
    from bip_ros.io.csv_data import load_csv, parse_columns

    items: list[tuple[str, Path]] = []
    for raw in inputs:
        path = Path(raw)
        if not path.exists():
            raise CliError(f'{raw}: no such file or directory')
        if path.is_dir() and _csv_folder(path):
            items.extend(('csv', p) for p in _csv_folder(path))
        elif path.is_dir():
            from bip_ros.io.bags import find_bags
            items.extend(('bag', p) for p in find_bags(path))
        else:
            items.append(('csv', path))
    out: list[Sequence_] = []
    for kind, path in _progress(items, 'loading', progress):
        if kind == 'csv':
            data = load_csv(path)
            if observed_columns is None:
                raise CliError(f'{path}: CSV input needs --observed-columns A:B')
            obs = np.asarray(parse_columns(observed_columns, data.shape[1]), dtype=int)
            if obs.size == data.shape[1]:
                raise CliError(f'--observed-columns {observed_columns} leaves no controlled column '
                               f'in {path}')
            out.append(Sequence_(str(path), data, [f'col{i}' for i in range(data.shape[1])],
                                 [''] * data.shape[1], obs, CSV_RATE_HZ, {}))
        else:
            from bip_ros.io.bags import load_demonstration
            data, names, info = load_demonstration(path, rate_hz=rate_hz,
                                                   controlled_topic=controlled_topic)
            units = ['m'] * 3 + ['Pa'] * (len(names) - 3)
            out.append(Sequence_(str(path), data, list(names), units, np.arange(3), rate_hz,
                                 dict(info)))
    if not out:
        raise CliError('no inputs')
    first = out[0]
    for s in out[1:]:
        if s.dof_names != first.dof_names or not np.array_equal(s.observed_idx, first.observed_idx):
            raise CliError(f'{s.source}: {s.data.shape[1]} DoFs {s.dof_names[:4]}... do not match '
                           f'{first.source}')
    return out


def _progress(items, desc: str, enabled: bool):
    if not enabled or len(items) < 2:
        return items
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return items
    return tqdm(items, desc=desc, unit='input', file=sys.stderr, leave=False)


# ---------------------------------------------------------------------- train
def _add_train(sub) -> None:
    p = sub.add_parser('train', help='learn a BIP model from demonstrations',
                       description='Learn a BIP model from CSV files or rosbag2 (MCAP) bags.')
    p.add_argument('inputs', nargs='+', metavar='INPUT',
                   help='CSV file, folder of CSV files, bag directory, or folder of bags')
    p.add_argument('--out', required=True, help='model file to write (exactly this path)')
    p.add_argument('--observed-columns', metavar='A:B',
                   help='observed DoFs of CSV inputs, a Python slice (end exclusive)')
    p.add_argument('--rate-hz', type=float, default=30.0,
                   help='resampling rate for bag inputs (CSV inputs are 30 Hz)')
    p.add_argument('--controlled-topic', default='/pam/state',
                   help='bag topic of the controlled DoFs (default /pam/state)')
    p.add_argument('--n-basis', type=int, default=15, help='Gaussian bases per DoF')
    p.add_argument('--width', type=float, default=None,
                   help='basis width (std, in phase units; default: centre spacing)')
    p.add_argument('--no-scale', action='store_true', help='do not standardise DoFs')
    p.add_argument('--shrinkage', type=float, default=None,
                   help='fixed covariance shrinkage in [0, 1] (default: Schäfer-Strimmer optimal)')
    p.add_argument('--noise-inflation', type=float, default=None,
                   help='multiply the fitted measurement noise variance (default 25)')
    p.add_argument('--quiet', action='store_true', help='no progress bar or summary')
    p.set_defaults(func=cmd_train)


def cmd_train(args) -> int:
    from bip_ros.core.model import BipModel

    seqs = load_inputs(args.inputs, args.observed_columns, args.rate_hz, args.controlled_topic,
                       progress=not args.quiet)
    first = seqs[0]
    if len({s.rate_hz for s in seqs}) != 1:
        raise CliError('inputs have different sample rates')
    model = BipModel.train([s.data for s in seqs], first.observed_idx, dof_names=first.dof_names,
                           units=first.units, sample_rate_hz=first.rate_hz, n_basis=args.n_basis,
                           width=args.width, scale=not args.no_scale, shrinkage=args.shrinkage,
                           info={'sources': len(seqs)},
                           **({} if args.noise_inflation is None
                              else {'noise_inflation': args.noise_inflation}))
    out = Path(args.out)
    if out.parent and not out.parent.exists():
        raise CliError(f'{out.parent}: output directory does not exist')
    model.save(out)
    if not args.quiet:
        print(f'trained on {model.n_demos} demonstrations: {model.n_dof} DoFs '
              f'({len(model.observed_idx)} observed), state {model.state_dim}, '
              f'shrinkage {model.shrinkage:.3f} -> {out}')
    return 0


# ---------------------------------------------------------------------- evaluate
def _add_evaluate(sub) -> None:
    p = sub.add_parser('evaluate', help='replay inputs through the filter and score them',
                       description='Replay each input\'s observed DoFs through the filter, one '
                                   'sample at a time, and write metrics as JSON.')
    p.add_argument('inputs', nargs='+', metavar='INPUT')
    p.add_argument('--model', required=True, help='model file from `bip-ros train`')
    p.add_argument('--json', required=True, metavar='OUT', help='metrics file to write')
    p.add_argument('--rate-hz', type=float, default=None,
                   help='predictions per second (default: after every sample)')
    p.add_argument('--observed-columns', metavar='A:B',
                   help='observed DoFs of CSV inputs (default: the model\'s split)')
    p.add_argument('--controlled-topic', default='/pam/state')
    p.add_argument('--quiet', action='store_true')
    p.set_defaults(func=cmd_evaluate)


def cmd_evaluate(args) -> int:
    from bip_ros.core.evaluation import aggregate, evaluate_sequence
    from bip_ros.core.model import BipModel

    model = BipModel.load(args.model)
    observed = args.observed_columns
    if observed is None:
        obs = model.observed_idx
        if obs.size and np.array_equal(obs, np.arange(obs[0], obs[-1] + 1)):
            observed = f'{obs[0]}:{obs[-1] + 1}'
    if args.rate_hz is not None and not (np.isfinite(args.rate_hz) and args.rate_hz > 0):
        raise CliError(f'--rate-hz must be positive, got {args.rate_hz}')
    seqs = load_inputs(args.inputs, observed, model.sample_rate_hz, args.controlled_topic,
                       progress=False)
    results = []
    for s in _progress(seqs, 'evaluating', not args.quiet):
        if s.data.shape[1] != model.n_dof:
            raise CliError(f'{s.source}: {s.data.shape[1]} columns, the model has {model.n_dof} DoFs')
        if not np.array_equal(s.observed_idx, model.observed_idx):
            raise CliError(f'{s.source}: observed columns {s.observed_idx.tolist()} differ from '
                           f'the model\'s {model.observed_idx.tolist()}')
        metrics, _ = evaluate_sequence(model, s.data, s.rate_hz, args.rate_hz)
        results.append({'input': s.source, **metrics})
    report = {'inputs': results, 'aggregate': aggregate(results)}
    Path(args.json).write_text(json.dumps(report, indent=2))
    if not args.quiet:
        a = report['aggregate']
        print(f'{len(results)} inputs: rmse 25/50/75/100 % = '
              f'{a["rmse_25"]:.4g} / {a["rmse_50"]:.4g} / {a["rmse_75"]:.4g} / {a["rmse_100"]:.4g}, '
              f'end phase error {a["phase_error_end"]:.3f}, update {a["update_ms_mean"]:.3f} ms '
              f'mean -> {args.json}')
    return 0


# ---------------------------------------------------------------------- demo data
def _add_demo_data(sub) -> None:
    p = sub.add_parser('demo-data', help='write a small synthetic CSV data set')
    p.add_argument('--out', required=True, help='folder to write train/ and test/ CSVs into')
    p.add_argument('--seed', type=int, default=0)
    p.set_defaults(func=cmd_demo_data)


def cmd_demo_data(args) -> int:
    from bip_ros.core.synthetic import write_csv_set

    n_train, n_test = write_csv_set(Path(args.out), seed=args.seed)
    print(f'wrote {n_train} training and {n_test} test CSVs under {args.out}')
    return 0


SUBCOMMANDS: list[Callable] = [_add_train, _add_evaluate, _add_demo_data]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='bip-ros', description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    for add in SUBCOMMANDS:
        add(sub)
    for module in ('bip_ros.sim.cli', 'bip_ros.graph.handshake', 'bip_ros.experiment.report'):
        try:
            mod = __import__(module, fromlist=['add_parser'])
        except ModuleNotFoundError as exc:
            if exc.name != module:
                raise
            continue
        mod.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from bip_ros.core.model import ModelError
    known: tuple = (CliError, ModelError, FileNotFoundError, ValueError)
    try:
        return int(args.func(args) or 0)
    except known as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f'bip-ros: error: {msg}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())

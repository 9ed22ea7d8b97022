"""``bip-ros evaluate``: replay inputs through the filter and write their metrics as JSON."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from bip_ros.cli.errors import CliError

__all__ = ['add_parser', 'cmd_evaluate']


def add_parser(sub) -> None:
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
    p.add_argument('--filter', choices=('ekf', 'ebip'), default=None,
                   help='filter to replay with (default: the one the model was trained for, '
                        'else ekf)')
    p.add_argument('--quiet', action='store_true')
    p.set_defaults(func=cmd_evaluate)


def _default_columns(model) -> str | None:
    """The model's observed DoFs as an ``A:B`` slice when they are contiguous."""
    obs = model.observed_idx
    if obs.size and np.array_equal(obs, np.arange(obs[0], obs[-1] + 1)):
        return f'{obs[0]}:{obs[-1] + 1}'
    return None


def _print_summary(report: dict, n: int, path: str) -> None:
    a = report['aggregate']
    print(f'{n} inputs: rmse 25/50/75/100 % = '
          f'{a["rmse_25"]:.4g} / {a["rmse_50"]:.4g} / {a["rmse_75"]:.4g} / {a["rmse_100"]:.4g}, '
          f'end phase error {a["phase_error_end"]:.3f}, update {a["update_ms_mean"]:.3f} ms '
          f'mean -> {path}')


def cmd_evaluate(args) -> int:
    from bip_ros.core.evaluation import aggregate, evaluate_sequence
    from bip_ros.core.model import BipModel
    from bip_ros.io.demonstrations import load_inputs, progress

    model = BipModel.load(args.model)
    observed = args.observed_columns
    if observed is None:
        observed = _default_columns(model)
    if args.rate_hz is not None and not (np.isfinite(args.rate_hz) and args.rate_hz > 0):
        raise CliError(f'--rate-hz must be positive, got {args.rate_hz}')
    kind = args.filter or str(model.info.get('filter', 'ekf'))
    if kind not in ('ekf', 'ebip'):
        raise CliError(f'{args.model}: model info names an unknown filter {kind!r}')
    demos = load_inputs(args.inputs, observed, model.sample_rate_hz, args.controlled_topic)
    results = []
    for s in progress(demos, 'evaluating', not args.quiet):
        if s.data.shape[1] != model.n_dof:
            raise CliError(f'{s.source}: {s.data.shape[1]} columns, the model has {model.n_dof} DoFs')
        if not np.array_equal(s.observed_idx, model.observed_idx):
            raise CliError(f'{s.source}: observed columns {s.observed_idx.tolist()} differ from '
                           f'the model\'s {model.observed_idx.tolist()}')
        metrics, _ = evaluate_sequence(model, s.data, s.rate_hz, args.rate_hz, kind=kind)
        results.append({'input': s.source, **metrics})
    report = {'filter': kind, 'inputs': results, 'aggregate': aggregate(results)}
    Path(args.json).write_text(json.dumps(report, indent=2))
    if not args.quiet:
        _print_summary(report, len(results), args.json)
    return 0

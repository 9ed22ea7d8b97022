#!/usr/bin/env python3
"""Control lag of ``bip-ros handshake`` over several runs per speed, with the residual split.

Each run is one graph (sim_partner, ``graph.handshake.run_handshake``) with its streams kept
(``streams.npz``); per run the lag / RMSE / outside numbers of the graph analysis and the parts
of the residual (:mod:`bip_ros.graph.lag_parts`) are printed, then mean and spread per speed
and setting. Settings: ``base`` (the graph before issue 13: features off, 3 Hz, alpha/beta
0.5/0.1, fixed-rate tick), ``prev`` (the defaults with smoother ``tick_on_trajectory`` off),
``on`` (the graph's defaults) and any ``name:key=value,...`` of bip_node (``b.``) or smoother
(``s.``) parameters, e.g. ``noanchor:b.reference_anchor_tolerance_pa=0``. ``driver_hz`` is
the driver loop's rate: a run far below 500 Hz was starved of CPU.

    python bench/lag_graph.py [--runs 3] [--speeds fast,normal,slow] [--settings base,on]
                              [--out DIR] [--analyse DIR]

``--analyse DIR`` re-reads the streams of an earlier ``--out DIR`` without running anything.
"""
import argparse
import contextlib
import io
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def _parse_setting(spec: str) -> tuple[str, dict]:
    """``base`` / ``on`` / ``name:b.key=v,s.key=v`` -> (name, RunOptions keyword arguments)."""
    if spec == 'base':
        return spec, {'publish_rate_hz': 3.0, 'bip_params': {'feasible_trajectory': False},
                      'smoother_params': {'compensate_lag': False, 'alpha': 0.5, 'beta': 0.1,
                                          'tick_on_trajectory': False}}
    if spec == 'on':
        return spec, {}
    if spec == 'prev':                      # main before this branch: a fixed-rate tick
        return spec, {'smoother_params': {'tick_on_trajectory': False}}
    name, _, rest = spec.partition(':')
    kw: dict = {'bip_params': {}, 'smoother_params': {}}
    for item in filter(None, rest.split(',')):
        key, _, val = item.partition('=')
        node, _, par = key.partition('.')
        v = json.loads(val) if val not in ('true', 'false') else val == 'true'
        kw['bip_params' if node == 'b' else 'smoother_params'][par] = v
    return name, kw


def _run(out: Path, speed: str, setting: str, k: int, duration_s: float) -> Path:
    from bip_ros.graph.handshake import RunOptions, run_handshake
    name, kw = _parse_setting(setting)
    d = out / f'{name}_{speed}_{k}'
    opts = RunOptions(duration_s=duration_s, speed=speed, keep_streams=True, **kw)
    from bip_ros.graph.errors import GraphError
    for attempt in range(2):                # a start-up under heavy load can time out
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                run_handshake(opts, d)
            break
        except GraphError as exc:
            print(f'{name} {speed} #{k}: {exc} (attempt {attempt + 1})', flush=True)
    return d


def _lead(setting: str):
    """The smoother's feed-forward in ``setting`` (None: compensate_lag off)."""
    if not _parse_setting(setting)[1].get('smoother_params', {}).get('compensate_lag', True):
        return None
    from bip_ros import paths
    from bip_ros.core.model import BipModel
    from bip_ros.params import MuscleSet
    from bip_ros.sim.lag_id import resolve_lag
    return resolve_lag(BipModel.load(paths.default_model_path()), MuscleSet.load()).lead_s


def _row(d: Path, setting: str) -> dict:
    from bip_ros.graph.lag_parts import graph_parts
    from bip_ros.graph.streams import load_streams
    s = json.loads((d / 'summary.json').read_text())
    parts = graph_parts(load_streams(d / 'streams.npz'), _lead(setting))
    return {'lag_ms': 1e3 * s.get('lag_moving_s', np.nan),
            'rmse_kpa': 1e-3 * s.get('lag_rmse_pa', np.nan),
            'outside': s.get('lag_outside', 0), 'final_phase': s.get('final_phase', np.nan),
            'driver_hz': s.get('driver_rate_hz', np.nan),   # < 450: a starved run
            **{k: v if k.endswith(('_ms', '_s')) else v * 1e-3 for k, v in parts.items()}}


def _fmt(vals: list[float]) -> str:
    a = np.asarray(vals, float)
    return f'{np.nanmean(a):.2f} ± {np.nanstd(a):.2f}' if a.size > 1 else f'{a[0]:.2f}'


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--runs', type=int, default=3)
    ap.add_argument('--speeds', default='fast,normal,slow')
    ap.add_argument('--settings', default='base,on')
    ap.add_argument('--duration', type=float, default=14.0)
    ap.add_argument('--out', type=Path, default=None)
    ap.add_argument('--analyse', type=Path, default=None)
    args = ap.parse_args()
    out = args.analyse or args.out or Path(tempfile.mkdtemp(prefix='bip_lag_graph_'))
    out.mkdir(parents=True, exist_ok=True)
    rows: dict = {}
    for k in range(args.runs):              # interleaved: the load drifts over the bench
        for speed in args.speeds.split(','):
            for setting in args.settings.split(','):
                name = _parse_setting(setting)[0]
                d = out / f'{name}_{speed}_{k}'
                if args.analyse is None:
                    _run(out, speed, setting, k, args.duration)
                if not (d / 'streams.npz').exists():
                    continue
                try:
                    r = _row(d, setting)
                except Exception as exc:  # noqa: BLE001 - keep running; --analyse later
                    print(f'{name} {speed} #{k}: analysis failed: {exc!r}', flush=True)
                    continue
                rows.setdefault((name, speed), []).append(r)
                print(f'{name} {speed} #{k}: ' + ', '.join(
                    f'{key} {v:.2f}' for key, v in r.items()), flush=True)
    keys = list(next(iter(rows.values()))[0]) if rows else []
    print(f'\nruns in {out}\n| setting | speed | n | ' + ' | '.join(keys) + ' |')
    print('|' + '---|' * (3 + len(keys)))
    for (name, speed), rs in rows.items():
        print(f'| {name} | {speed} | {len(rs)} | ' +
              ' | '.join(_fmt([r[key] for r in rs]) for key in keys) + ' |')


if __name__ == '__main__':
    main()

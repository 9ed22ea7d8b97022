#!/usr/bin/env python3
"""Temporal sweep: EKF, eBIP and the known-phase oracle against partner speed, pauses and a
still partner (bip_ros.experiment.temporal). Prints the table, writes out/temporal/temporal.png.

    python bench/temporal.py [--quick] [--seed 0] [--people 2] [--no-pause-hold] [--out out/temporal]

The full sweep is 16 cells x 24 recordings (about 4 CPU minutes); --quick is 8 cells x 6.
"""
import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bip_ros.experiment.temporal import (SweepConfig, plot_sweep, sweep_table,  # noqa: E402
                                         temporal_sweep)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--quick', action='store_true', help='fewer cells and partners (~1 min)')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--people', type=int, default=None, help='new participants per trajectory')
    ap.add_argument('--ensemble-size', type=int, default=None, help='eBIP members')
    ap.add_argument('--no-pause-hold', action='store_true',
                    help='switch the mid-reach pause rule (pause.PauseWatch, on by default) '
                         'off in both filters')
    ap.add_argument('--out', default='out/temporal')
    args = ap.parse_args()
    cfg = SweepConfig.quick(args.seed) if args.quick else SweepConfig(seed=args.seed)
    if args.people is not None:
        cfg = SweepConfig(**{**cfg.__dict__, 'n_people': args.people})
    if args.ensemble_size is not None:
        cfg = SweepConfig(**{**cfg.__dict__,
                             'filter_options': {'ebip': {'ensemble_size': args.ensemble_size}}})
    if args.no_pause_hold:
        opts = {k: {**cfg.filter_options.get(k, {}), 'pause_hold': False} for k in cfg.filters}
        cfg = SweepConfig(**{**cfg.__dict__, 'filter_options': opts})
    t0 = time.perf_counter()
    rows = temporal_sweep(cfg, progress=lambda name: print(f'  {name} ...', file=sys.stderr))
    print(sweep_table(rows))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plot_sweep(rows, out / 'temporal.png')
    print(f'\n{len(rows)} rows, {time.perf_counter() - t0:.1f} s -> {out / "temporal.png"}')


if __name__ == '__main__':
    main()

#!/usr/bin/env python3
"""Control lag and reachability of the BIP closed loop (issue 13): before/after per speed.

New simulated partners (fast / normal / slow, not in the training set) run through the core
closed loop (``sim.closed_loop.BipPolicy``) with the shipped model, once without and once with
lag compensation + the feasibility projection. Printed per speed: median lag of the moving
muscles between the published prediction and the measured pressure (cross-correlation over
the moving period), RMSE between them, published samples outside the reachable set, mean
Time-to-Completion and the lowest final phase.

With ``--graph`` it also runs ``bip-ros handshake`` (the node graph, simulated partner) with
the graph's defaults and prints the same numbers from its analysis.

    python bench/lag.py [--new 2] [--reps 1] [--seed 0] [--replan-hz H] [--baseline] [--graph] [--only off|on]
"""
import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bip_ros.experiment.lag import measure, summarize_runs  # noqa: E402


def _row(label: str, speed: str, r: dict) -> str:
    return (f'| {label} | {speed} | {r["lag_s"] * 1e3:.0f} ms | {r["rmse_pa"] / 1e3:.2f} kPa | '
            f'{r["rmse_above_noise_pa"] / 1e3:.2f} kPa | {r["rmse_true_pa"] / 1e3:.2f} kPa | '
            f'{int(r["outside"])} / {int(r["samples"])} ({100 * r["outside_share"]:.2f} %) | '
            f'{r["ttc"]:.3f} | {r["final_phase_min"]:.3f} | {int(r["n"])} |')


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--new', type=int, default=2, help='new partners per speed')
    ap.add_argument('--reps', type=int, default=1)
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--only', choices=('off', 'on'), default=None)
    ap.add_argument('--replan-hz', type=float, default=None,
                    help="trajectory re-plans per second (default: bip_node's publish_rate_hz)")
    ap.add_argument('--baseline', action='store_true',
                    help="the 'off' rows as main had them before issue 13: the paper's 3 Hz "
                         're-plans and smoother alpha/beta 0.5/0.1')
    ap.add_argument('--graph', action='store_true', help='also run bip-ros handshake')
    args = ap.parse_args()
    from bip_ros import paths
    from bip_ros.core.model import BipModel
    from bip_ros.sim.closed_loop import DEFAULT_REPLAN_HZ, BipPolicyConfig
    from bip_ros.sim.protocol import Simulator
    model = BipModel.load(paths.default_model_path())
    sim = Simulator.load(args.seed)
    print('| features | speed | lag (moving muscles, median) | RMSE pred vs meas | '
          'RMSE above sensor noise | RMSE pred vs true pressure | outside reachable set | TTC | '
          'min final phase | n |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    hz = DEFAULT_REPLAN_HZ if args.replan_hz is None else args.replan_hz
    for on in (False, True):
        if args.only is not None and on != (args.only == 'on'):
            continue
        t0 = time.perf_counter()
        paper = args.baseline and not on
        cfg = (BipPolicyConfig(replan_hz=3.0, alpha=0.5, beta=0.1) if paper
               else BipPolicyConfig(replan_hz=hz))
        runs = measure(model, sim, on, seed=args.seed, n_new=args.new, n_repetitions=args.reps,
                       config=cfg)
        label = (f'{"on" if on else "off"}, {cfg.replan_hz:g} Hz, '
                 f'alpha/beta {cfg.alpha:g}/{cfg.beta:g}')
        for speed, r in summarize_runs(runs).items():
            print(_row(label, speed, r))
        print(f'<!-- {time.perf_counter() - t0:.1f} s -->')
    if args.graph:
        from bip_ros.graph.lag_bench import graph_lag_rows
        for line in graph_lag_rows(baseline=args.baseline):
            print(line)


if __name__ == '__main__':
    main()

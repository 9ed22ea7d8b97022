#!/usr/bin/env python3
"""Is the simulated handshake learnable? BIP vs. the prior mean on held-out partners.

Trains on the simulated 108-demonstration training set, then replays new participants
following the 12 training trajectories at fast / normal / slow speed. Prints RMSE (Pa) of the
predicted muscle pressures at 25/50/75/100 % (docs/INTERFACES.md convention) per speed.

    python bench/learnability.py [--people 4] [--seed 0]
"""
import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bip_ros.sim.heldout import learnability_table  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--people', type=int, default=4)
    ap.add_argument('--seed', type=int, default=0)
    args = ap.parse_args()
    t0 = time.perf_counter()
    table = learnability_table(seed=args.seed, n_people=args.people)
    print(f'| speed | {" | ".join(f"RMSE {c} % (BIP / prior)" for c in (25, 50, 75, 100))} '
          f'| end phase error |')
    print('|---|---|---|---|---|---|')
    for speed, row in table.items():
        cells = [f'{row[f"rmse_{c}"][0]:.0f} / {row[f"rmse_{c}"][1]:.0f} Pa' for c in (25, 50, 75, 100)]
        print(f'| {speed} | {" | ".join(cells)} | {row["phase_error_end"][0]:.3f} |')
    print(f'\n{time.perf_counter() - t0:.1f} s')


if __name__ == '__main__':
    main()

"""Benchmark: write, read and load demonstration bags like the paper's training set.

    python bench/bag_io.py [--count 108] [--duration 10] [--out DIR]

Generates ``count`` synthetic recordings (hand 30 Hz, reference 10 Hz, state 100 Hz, 27
muscles), writes them with :func:`bip_ros.io.bags.write_recording`, reads them back with
:func:`read_recording` and loads them with :func:`load_demonstration`, and prints throughput.
Without ``--out`` the bags go into a temporary directory that is removed afterwards; an ``--out``
directory is kept (and must not hold bags of the same names).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bip_ros.io.bags import load_demonstration, read_recording, write_recording  # noqa: E402
from bip_ros.io.recording import Recording  # noqa: E402

N_MUSCLES = 27


def synthetic(index: int, duration: float, rng: np.random.Generator) -> Recording:
    """A smooth reach (minimum-jerk-like) with pressures loosely following it, plus noise."""
    hand_t = np.arange(int(round(duration * 30))) / 30.0
    ref_t = np.arange(int(round(duration * 10))) / 10.0
    state_t = np.arange(int(round(duration * 100))) / 100.0

    def s(t):
        x = np.clip(t / duration, 0, 1)
        return 10 * x**3 - 15 * x**4 + 6 * x**5

    goal = np.array([0.45, -0.1, 1.0]) + rng.normal(0, 0.03, 3)
    start = np.array([0.1, -0.3, 0.8])
    hand = start + s(hand_t)[:, None] * (goal - start) + rng.normal(0, 0.002, (len(hand_t), 3))
    gains = rng.uniform(0.5e5, 4e5, N_MUSCLES)
    base = rng.uniform(0.5e5, 1.5e5, N_MUSCLES)
    ref = base + s(ref_t)[:, None] * gains
    state = base + s(state_t - 0.08)[:, None] * gains + rng.normal(0, 500, (len(state_t),
                                                                         N_MUSCLES))
    return Recording(hand_t, hand, ref_t, ref, state_t, state,
                     [f'muscle_{i:02d}' for i in range(N_MUSCLES)],
                     {'participant': f'P{index % 3 + 1}', 'trajectory': str(index // 9 + 1),
                      'repetition': str(index % 3 + 1), 'speed': 'normal'})


def run(count: int, duration: float, out: Path, seed: int) -> list[tuple]:
    rng = np.random.default_rng(seed)
    recordings = [synthetic(i, duration, rng) for i in range(count)]
    n_msgs = sum(len(r.hand_t) + len(r.reference_t) + len(r.state_t) for r in recordings)
    paths = [out / f'demo_{i:03d}' for i in range(count)]

    t0 = time.perf_counter()
    for i, (path, rec) in enumerate(zip(paths, recordings)):
        write_recording(path, rec, start_time_ns=1_700_000_000_000_000_000 + i * 10**11)
    t_write = time.perf_counter() - t0
    size = sum(f.stat().st_size for p in paths for f in p.iterdir())

    t0 = time.perf_counter()
    back = [read_recording(p) for p in paths]
    t_read = time.perf_counter() - t0
    for rec, got in zip(recordings, back):  # a benchmark that reads garbage is no benchmark
        assert np.array_equal(rec.state, got.state) and np.array_equal(rec.hand, got.hand)

    t0 = time.perf_counter()
    demos = [load_demonstration(p)[0] for p in paths]
    t_load = time.perf_counter() - t0
    n_samples = sum(len(d) for d in demos)

    # Training from bags end to end: what `bip-ros train BAGS --out MODEL` does.
    from bip_ros.cli import main as cli
    t0 = time.perf_counter()
    code = cli(['train', str(out), '--out', str(out / 'bench_model.npz'), '--quiet'])
    t_train = time.perf_counter() - t0
    assert code == 0, 'bip-ros train failed'
    return [
        ('write_recording', count, n_msgs, t_write, size),
        ('read_recording', count, n_msgs, t_read, size),
        ('load_demonstration', count, n_samples, t_load, size),
        ('bip-ros train (bags)', count, n_samples, t_train, size),
    ], demos[0].shape


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--count', type=int, default=108, help='number of bags (default 108)')
    parser.add_argument('--duration', type=float, default=10.0, help='seconds per bag (10)')
    parser.add_argument('--out', type=Path, default=None,
                        help='keep the bags in this directory (default: a removed temp dir)')
    parser.add_argument('--seed', type=int, default=0)
    args = parser.parse_args(argv)
    if args.count < 1 or args.duration <= 0:
        parser.error('--count and --duration must be positive')

    if args.out is None:
        with tempfile.TemporaryDirectory(prefix='bip_bag_bench_') as tmp:
            rows, shape = run(args.count, args.duration, Path(tmp), args.seed)
    else:
        args.out.mkdir(parents=True, exist_ok=True)
        rows, shape = run(args.count, args.duration, args.out, args.seed)

    print(f'{args.count} bags x {args.duration:g} s (hand 30 Hz, reference 10 Hz, '
          f'state 100 Hz, {N_MUSCLES} muscles); demonstration array {shape}')
    print(f'{"step":<20} {"bags":>5} {"items":>9} {"time s":>8} {"items/s":>10} '
          f'{"ms/bag":>8} {"MB/s":>7}')
    for name, bags, items, seconds, size in rows:
        print(f'{name:<20} {bags:>5} {items:>9} {seconds:>8.2f} {items / seconds:>10.0f} '
              f'{1e3 * seconds / bags:>8.1f} {size / 1e6 / seconds:>7.1f}')
    print('items: messages for write/read, output samples (rows) for load/train; '
          f'total bag size {rows[0][4] / 1e6:.1f} MB')
    return 0


if __name__ == '__main__':
    sys.exit(main())

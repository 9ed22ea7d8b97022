"""The paper's simulated data sets on disk: demonstration and test bags, and the package's
shipped defaults (a few test bags and the default model). Nothing here imports rclpy."""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path
from typing import Sequence

__all__ = ['DEFAULT_TEST_BAGS', 'DatasetError', 'bag_name', 'write_bags', 'simulate_sets',
           'make_defaults']

#: test bags shipped in ``bags/`` by ``make_defaults``: one per speed, a trained participant
DEFAULT_TEST_BAGS = 3


class DatasetError(ValueError):
    """A data set that cannot be written as asked."""


def bag_name(info: dict, index: int) -> str:
    """The bag folder name of a recording: kind, participant, trajectory, speed, repetition."""
    kind = info.get('kind', 'demo')
    parts = [kind, info.get('participant', ''), info.get('trajectory_id', ''),
             info.get('speed', ''), f'r{info.get("repetition", index)}']
    return '_'.join(p for p in parts if p)


def write_bags(recordings, out: Path, progress: bool) -> list[Path]:
    """One bag per recording under ``out``; refuses to overwrite (BagError)."""
    from bip_ros.io.bags import BagError, write_recording
    out.mkdir(parents=True, exist_ok=True)
    names = [bag_name(r.info, i) for i, r in enumerate(recordings)]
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
                  trajectories: int = 12, duration_s: float = 10.0, progress: bool = False,
                  interactions: Sequence[str] | None = None):
    """``{'training': [Recording...], 'test': [...]}`` for ``which`` in training/test/all.

    With ``interactions`` (names of ``sim.repertoire``) every set is simulated once per
    interaction, each recording labelled (``interaction`` in its info, so in the bag's
    custom_data) and keyed ``'<set>/<interaction>'``: one folder per label."""
    from bip_ros.sim import protocol
    sim = protocol.Simulator.load(seed)
    labelled = interactions is not None
    out = {}
    for name in (interactions if labelled else ['handshake']):
        suffix = f'/{name}' if labelled else ''
        if which in ('training', 'all'):
            out['training' + suffix] = protocol.training_set(
                seed, n_trajectories=trajectories, n_participants=participants or 3,
                n_repetitions=repetitions or 3, progress=progress, duration_s=duration_s,
                sim=sim, interaction=name, labelled=labelled)
        if which in ('test', 'all'):
            out['test' + suffix] = protocol.static_test_set(
                seed, n_trained=participants or 3, n_new=new_participants,
                n_repetitions=repetitions or 2, progress=progress, duration_s=duration_s,
                sim=sim, interaction=name, labelled=labelled)
    return out


def make_defaults(share: Path, seed: int = 0, progress: bool = False) -> tuple[list[Path], Path]:
    """Regenerate ``share/bags`` (a few test bags) and ``share/models/default_model.npz``.

    The model is trained exactly as ``bip-ros train`` would on the 108 training bags
    (written to a temporary folder and read back)."""
    from bip_ros.io.demonstrations import load_inputs, train_model
    from bip_ros.sim import protocol
    bags_dir, model = share / 'bags', share / 'models' / 'default_model.npz'
    if bags_dir.exists() and any(bags_dir.iterdir()):
        raise DatasetError(f'{bags_dir} is not empty; remove it to regenerate the defaults')
    sim = protocol.Simulator.load(seed)
    tests = protocol.static_test_set(seed, n_trained=1, n_new=0, n_repetitions=1,
                                     progress=progress, sim=sim)
    chosen = [r for r in tests if r.info['speed'] != 'none'][:DEFAULT_TEST_BAGS]
    written = write_bags(chosen, bags_dir, progress)
    training = protocol.training_set(seed, progress=progress, sim=sim)
    model.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix='bip_ros_train_') as tmp:
        write_bags(training, Path(tmp) / 'training', progress)
        demos = load_inputs([str(Path(tmp) / 'training')], None, 30.0, '/pam/state')
        train_model(demos).save(model)
    return written, model

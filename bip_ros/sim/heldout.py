"""Held-out simulated partners on the training trajectories, and the prior-mean baseline.

Used by the learnability test and ``bench/learnability.py``: a model trained on the
simulated training set must predict the robot's pressures for partners it has never seen
better than the prior mean trajectory does.
"""
from __future__ import annotations

import numpy as np

from bip_ros.core.evaluation import evaluate_sequence
from bip_ros.core.model import BipModel
from bip_ros.core.tuning import train_tuned

from .partner import Partner, make_participants
from .protocol import (TRAINING_END_POINTS, Simulator, run_interactions, training_set,
                       training_trajectories)

SPEEDS = ('fast', 'normal', 'slow')


def heldout_recordings(sim: Simulator, seed: int = 0, n_people: int = 4,
                       speeds=SPEEDS, n_trajectories: int = 12):
    """New participants (``N1``...) following the training trajectories at each speed."""
    policies = training_trajectories(sim, TRAINING_END_POINTS[:n_trajectories], seed)
    people = make_participants(n_people, seed=seed + 1000, prefix='N')
    partners, pols, infos = [], [], []
    for j, pol in enumerate(policies):
        for person in people:
            for speed in speeds:
                partners.append(Partner(person, speed, 'follow'))
                pols.append(pol)
                infos.append({'kind': 'heldout', 'participant': person.participant,
                              'trajectory_id': f'T{j + 1:02d}', 'speed': speed})
    return run_interactions(partners, pols, 10.0, sim=sim, seed=seed + 1, infos=infos)


def prior_rmse(model: BipModel, data: np.ndarray) -> dict[str, float]:
    """RMSE of the prior mean trajectory, by the same checkpoint convention as evaluate."""
    T = data.shape[0]
    ctl = model.controlled_idx
    prior = model.mean_trajectory(T)[:, ctl]
    out = {}
    for c in (25, 50, 75):
        n = int(np.ceil(c / 100 * T - 1e-9))
        out[f'rmse_{c}'] = float(np.sqrt(np.mean((prior[n:] - data[n:, ctl]) ** 2)))
    out['rmse_100'] = float(np.sqrt(np.mean((prior[-1] - data[-1, ctl]) ** 2)))
    return out


def learnability_table(seed: int = 0, n_people: int = 4, n_trajectories: int = 12,
                       n_basis: int = 15) -> dict[str, dict[str, tuple[float, float]]]:
    """``{speed: {rmse_c: (bip, prior)}}`` in Pa, plus ``phase_error_end`` (bip only)."""
    sim = Simulator.load(seed)
    train = training_set(seed=seed, sim=sim)
    names = ['hand_x', 'hand_y', 'hand_z'] + list(train[0].muscle_names)
    model = train_tuned([r.to_array() for r in train], slice(0, 3),
                        participants=[r.info.get('participant') for r in train],
                        dof_names=names, units=['m'] * 3 + ['Pa'] * (len(names) - 3),
                        n_basis=n_basis)
    test = heldout_recordings(sim, seed, n_people, n_trajectories=n_trajectories)
    rows: dict[str, dict[str, list]] = {}
    for rec in test:
        data = rec.to_array()
        bip, _ = evaluate_sequence(model, data)
        base = prior_rmse(model, data)
        row = rows.setdefault(rec.info['speed'], {})
        for key, value in base.items():
            row.setdefault(key, []).append((bip[key], value))
        row.setdefault('phase_error_end', []).append((bip['phase_error_end'], np.nan))
    return {sp: {k: tuple(np.mean(np.array(v), axis=0)) for k, v in row.items()}
            for sp, row in rows.items()}

"""Choose the filter's noise from the data: cross-validation across demonstrators.

What is chosen: a scale of the measurement-noise variance per observed DoF group (DoFs that
share a unit, e.g. the three hand coordinates in m), relative to the basis-fit residual
variance, and the phase process noise ``phase_accel_noise``. How: every candidate is run by
the filter itself on demonstrations it was not trained on -- leave-one-participant-out when
the demonstrations carry participant ids, ``k``-fold (seeded) otherwise -- and scored on

* ``ctl``: the error of the controlled DoFs, the robot's prediction: mean squared error in
  scaled (per-DoF standardised) units of the roll-out from the filter's current phase to the
  end, at 25 / 50 / 75 / 100 % of each held-out demonstration (the ``evaluate``
  convention), plus the squared end-phase error;
* ``loglik``: the filter's own one-step predictive log-likelihood of the observed DoFs, per
  observation (scaled units).

Criterion: the smallest ``ctl``; candidates within ``tie_rel`` (2 %) of it are told apart by
the larger ``loglik``. Why not the log-likelihood alone: it is the proper score of the
observation model but, because it rewards one-step tracking of the hand, it prefers the
smallest noise, with which the phase follows every wiggle of the hand and the predictions
for the controlled DoFs -- what the robot executes -- get worse; the controlled error sees
the phase and the weights at once. Why not the controlled error alone: it is flat between
neighbouring candidates on small data, where the likelihood still tells calibrated noise
from over-confident noise.

``train_tuned`` is the one training path of ``bip-ros train``, ``report``, the learnability
bench and the shipped model: it trains on all demonstrations and saves the choice and the
score table in the model (``BipModel.phase_accel_noise``, ``BipModel.noise_tuning``).
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from .filter import BipFilter
from .filter_config import FilterConfig
from .model import BipModel, ModelError

__all__ = ['TuningConfig', 'Candidate', 'observed_groups', 'make_folds', 'cross_validate',
           'train_tuned']

CHECKPOINTS = (0.25, 0.5, 0.75, 1.0)


@dataclass(frozen=True)
class TuningConfig:
    """The candidates and the cross-validation plan."""

    noise_scales: tuple[float, ...] = (1.0, 3.0, 10.0, 30.0, 100.0)   # x fit residual variance
    phase_accel_noises: tuple[float, ...] = (1e-4, 1e-3, 1e-2)      # 1/s^3
    n_folds: int = 5                  # k of k-fold when there are no participant ids
    max_eval_per_fold: int = 12       # held-out demonstrations scored per fold (seeded pick)
    seed: int = 0
    tie_rel: float = 0.02             # ctl within this fraction of the best: a tie


@dataclass
class Candidate:
    """One noise setting and its cross-validated scores."""

    scales: dict[str, float]
    phase_accel_noise: float
    ctl: float = math.nan             # controlled-DoF error (lower is better)
    loglik: float = math.nan          # observed-DoF predictive log-likelihood per step

    def label(self) -> str:
        s = ' '.join(f'{g}x{v:g}' for g, v in self.scales.items())
        return f'R {s}, q {self.phase_accel_noise:g}'

    def to_dict(self) -> dict:
        return {'scales': dict(self.scales), 'phase_accel_noise': self.phase_accel_noise,
                'ctl': self.ctl, 'loglik': self.loglik}


def observed_groups(units: Sequence[str], observed_idx: Sequence[int]) -> dict[str, list[int]]:
    """Observed DoF indices grouped by unit (``'observed'`` for DoFs without a unit)."""
    out: dict[str, list[int]] = {}
    for i in observed_idx:
        out.setdefault(units[i] or 'observed', []).append(int(i))
    return out


def make_folds(n: int, participants: Sequence[str] | None, n_folds: int,
               seed: int) -> tuple[list[np.ndarray], str]:
    """Held-out index sets and how they were made (leave-one-participant-out or k-fold)."""
    if participants is not None and len(set(participants)) >= 2:
        names = sorted(set(participants))
        parts = np.asarray(participants)
        return [np.flatnonzero(parts == p) for p in names], \
            f'leave-one-participant-out ({len(names)} participants)'
    k = max(2, min(int(n_folds), n))
    perm = np.random.default_rng(seed).permutation(n)
    return [np.sort(perm[i::k]) for i in range(k)], f'{k}-fold (seed {seed})'


def _with_noise(model: BipModel, resid: np.ndarray, groups: dict[str, list[int]],
                cand: Candidate) -> BipModel:
    """``model`` with the observed noise variance = residual x the candidate's group scale."""
    from dataclasses import replace
    nv = model.noise_var.copy()
    for g, idx in groups.items():
        nv[idx] = resid[idx] * cand.scales[g]
    return replace(model, noise_var=nv, phase_accel_noise=cand.phase_accel_noise)


def _score_demo(model: BipModel, demo: np.ndarray, dt: float) -> tuple[float, float]:
    """``(ctl, summed loglik)`` of one held-out demonstration."""
    # the paper's constant-velocity filter: the noise is the EKF's, and the still-hand rules
    # (bip_ros.core.stillness) act where the demonstrations rest, which a held-out
    # demonstration at the demonstrators' own pace does not exercise; scoring them here moved
    # the choice on the handwritten set to a noise that predicts its test split worse
    filt = BipFilter(model, FilterConfig(stillness_false_alarm=0.0))
    obs, ctl = model.observed_idx, model.controlled_idx
    z_ctl = model.to_scaled(demo[:, ctl], ctl)
    T = demo.shape[0]
    marks = {max(int(math.ceil(c * T - 1e-9)), 1): c for c in CHECKPOINTS}
    y = demo[:, obs]
    ll, err = 0.0, []
    for k in range(T):
        filt.assimilate(y[k], 0.0 if k == 0 else dt)
        ll += filt.last_log_likelihood
        if k + 1 in marks:
            rest = T - (k + 1)
            pred = (filt.rollout(n_samples=rest).controlled if rest > 0
                    else filt.state_at_phase()[0][None, :])
            truth = z_ctl[k + 1:] if rest > 0 else z_ctl[-1:]
            err.append(float(np.mean((model.to_scaled(pred, ctl) - truth) ** 2)))
    return float(np.mean(err)) + (1.0 - filt.phase) ** 2, ll / T


def cross_validate(folds: list[tuple[BipModel, np.ndarray, list[np.ndarray]]],
                   groups: dict[str, list[int]], candidates: list[Candidate],
                   progress: bool = False) -> None:
    """Fill ``ctl`` and ``loglik`` of every candidate (in place).

    ``folds``: per fold the model trained without the held-out demonstrations, its fit
    residual variance per DoF and the held-out demonstrations.
    """
    items = list(candidates)
    if progress and len(items) > 1:
        try:
            from tqdm import tqdm
            items = tqdm(items, desc='cross-validating noise', unit='candidate',
                         file=sys.stderr, leave=False)
        except ImportError:  # pragma: no cover - tqdm is a dependency
            pass
    for cand in items:
        ctl, ll = [], []
        for model, resid, held in folds:
            m = _with_noise(model, resid, groups, cand)
            dt = 1.0 / m.sample_rate_hz
            for demo in held:
                c, l_ = _score_demo(m, demo, dt)
                ctl.append(c)
                ll.append(l_)
        cand.ctl, cand.loglik = float(np.mean(ctl)), float(np.mean(ll))


def _best(cands: list[Candidate], tie_rel: float) -> Candidate:
    scored = [c for c in cands if math.isfinite(c.ctl)]
    if not scored:
        raise ModelError('cross-validation scored no candidate (the filter failed on all)')
    floor = min(c.ctl for c in scored)
    close = [c for c in scored if c.ctl <= floor * (1.0 + tie_rel)]
    return max(close, key=lambda c: c.loglik)


def _grid(groups: dict[str, list[int]], cfg: TuningConfig, fixed_scale: float | None,
          fixed_q: float | None, start: Candidate | None = None,
          vary: str | None = None) -> list[Candidate]:
    """Candidates: the full grid for one group; along one coordinate (``vary``) otherwise."""
    scales = (fixed_scale,) if fixed_scale is not None else cfg.noise_scales
    qs = (fixed_q,) if fixed_q is not None else cfg.phase_accel_noises
    if len(groups) == 1 or start is None:
        g = list(groups)
        return [Candidate({k: s for k in g}, q) for s in scales for q in qs]
    if vary == 'q':
        return [Candidate(dict(start.scales), q) for q in qs]
    return [Candidate({**start.scales, vary: s}, start.phase_accel_noise) for s in scales]


def train_tuned(demos: Sequence[np.ndarray], observed, participants: Sequence[str] | None = None,
                tuning: TuningConfig | None = None, progress: bool = False,
                log: Callable[[str], None] | None = None,
                phase_accel_noise: float | None = None, **train_kwargs) -> BipModel:
    """``BipModel.train`` with the noise chosen by cross-validation (see the module doc).

    ``train_kwargs`` go to ``BipModel.train``; a given ``noise_inflation`` fixes the
    measurement noise (no search over it), a given ``phase_accel_noise`` fixes that. ``log``
    receives the per-candidate score lines and the choice.
    """
    cfg = tuning or TuningConfig()
    demos = [np.asarray(d, float) for d in demos]
    fixed_inflation = train_kwargs.pop('noise_inflation', None)
    full = BipModel.train(demos, observed, noise_inflation=1.0, **train_kwargs)
    groups = observed_groups(full.units, full.observed_idx)
    if len(demos) < 2:
        raise ModelError('choosing the noise by cross-validation needs at least 2 '
                         'demonstrations (give --noise-inflation and --phase-accel-noise)')
    index_sets, how = make_folds(len(demos), participants, cfg.n_folds, cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    folds = []
    for held in index_sets:
        keep = np.setdiff1d(np.arange(len(demos)), held)
        if keep.size == 0:
            continue
        pick = held if held.size <= cfg.max_eval_per_fold else np.sort(
            rng.choice(held, cfg.max_eval_per_fold, replace=False))
        m = BipModel.train([demos[i] for i in keep], observed, noise_inflation=1.0,
                           **train_kwargs)
        folds.append((m, m.noise_var.copy(), [demos[i] for i in pick]))
    fs = None if fixed_inflation is None else float(fixed_inflation)
    fq = None if phase_accel_noise is None or phase_accel_noise < 0 else float(phase_accel_noise)
    tried: list[Candidate] = []
    if fs is not None and fq is not None:
        best = Candidate({g: fs for g in groups}, fq)
    else:
        cands = _grid(groups, cfg, fs, fq)
        if len(groups) > 1:      # coordinate search from the grid's middle, two rounds
            mid = Candidate({g: cfg.noise_scales[len(cfg.noise_scales) // 2] if fs is None
                             else fs for g in groups},
                            cfg.phase_accel_noises[len(cfg.phase_accel_noises) // 2]
                            if fq is None else fq)
            best = mid
            for _ in range(2):
                for vary in ([] if fq is not None else ['q']) + ([] if fs is not None
                                                                else list(groups)):
                    cands = _grid(groups, cfg, fs, fq, best, vary)
                    cross_validate(folds, groups, cands, progress)
                    tried.extend(cands)
                    best = _best(cands, cfg.tie_rel)
        else:
            cross_validate(folds, groups, cands, progress)
            tried.extend(cands)
            best = _best(cands, cfg.tie_rel)
    say = log or (lambda _m: None)
    if tried:
        say(f'noise by cross-validation, {how}, {sum(len(f[2]) for f in folds)} held-out '
            f'demonstrations scored per candidate')
        say(f'  {"candidate":<34} {"ctl error":>10} {"loglik/step":>12}')
        for c in tried:
            mark = '  <- chosen' if c is best else ''
            say(f'  {c.label():<34} {c.ctl:10.4f} {c.loglik:12.3f}{mark}')
        say(f'chose {best.label()}: smallest controlled-DoF error (ties within '
            f'{cfg.tie_rel:.0%} broken by the observed log-likelihood)')
    record = {'criterion': 'min ctl (controlled-DoF scaled MSE at 25/50/75/100 % + end-phase '
                           f'error^2), ties within {cfg.tie_rel:g} by max loglik',
              'folds': how, 'groups': {g: [full.dof_names[i] for i in idx]
                                       for g, idx in groups.items()},
              'chosen': best.to_dict(), 'candidates': [c.to_dict() for c in tried]}
    resid = full.noise_var.copy()
    model = _with_noise(full, resid, groups, best)
    # controlled DoFs keep the untuned convention (their noise never enters the filter)
    ctl = model.controlled_idx
    model.noise_var[ctl] = resid[ctl] * float(fixed_inflation or 25.0)
    model.training = {**model.training, 'noise_inflation': fixed_inflation}
    model.noise_tuning = record
    model.validate()
    return model

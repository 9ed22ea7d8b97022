"""Which primitive is the partner starting? One filter per primitive, weighed by evidence.

**Evidence ``'reach'`` (the default): the shape of the hand path.** The probabilities are
``P(k | y) = softmax_k(log pi_k + log p_k(y_t | y0))``, the snapshot reach likelihood of
:mod:`bip_ros.core.reach` (goal-directed straight reach or the primitive's demonstrated path,
both with the progress / phase marginalised, so neither the onset nor the speed of the reach
count): ``y0`` is the mean of the first ``start_samples`` observations of the interaction
(the still hand before the reach), ``y_t`` the mean of the last ``smoothing_samples``; the
hand has *arrived* when ``y_t`` is over ``arrived_distance_m`` from ``y0`` and moved slower
than ``arrived_speed_mps`` over the window. The filter evidence below ranked the primitives
by when each expects the onset (the demonstrations are partners following a robot ramp,
the test partners lead at their own pace): on 90 new leading partners it was right at 40 %
of the reach in 78 % of the trials, the reach evidence in 100 % (``bench/recognition.py``).
The snapshot is not a product over samples, so its confidence does not grow with the number
of (correlated) samples of one path: the commit threshold is 0.999 (on validation partners,
seed 200: no wrong commit at 0.999, 2 % never committed; at 0.9999 19 % never commit).
The filters still run on every observation (their phase is the one the node reports before
a commit, and the committed one takes over from there).

**Evidence ``'filter'``.** Every observation goes to every primitive's
:class:`~bip_ros.core.filter.BipFilter`. Each filter's observation predictive likelihood
``p_k(y_t | y_<t)`` (the Gaussian of its innovation, ``BipFilter.last_log_likelihood``) is
converted to data units (the filters work on each primitive's own standardised DoFs, so
``- sum(log scale_obs)`` is added; without it the primitives' likelihoods would not be
comparable) and accumulated with a forgetting factor ``lambda`` towards the prior ``pi``::

    s_k(0) = log pi_k
    s_k(t) = lambda * s_k(t - 1) + (1 - lambda) * log pi_k + log p_k(y_t | y_<t)
           = log pi_k + sum_{u <= t} lambda^(t - u) log p_k(y_u | y_<u)

    P(k | y_1..t) = softmax_k s_k(t)

``lambda = 1`` is the exact Bayesian posterior over primitives; ``lambda < 1`` bounds the
weight of old evidence to ``1 / (1 - lambda)`` observations, so a run of observations that
favour a primitive by chance (the still hand before the reach, which every primitive explains
alike, or a filter whose phase locked on late) cannot outvote what the reach shows now. The
value is chosen by ``bench/recognition.py`` on held-out partners: ``lambda < 1`` also caps the
log-odds a primitive can reach (at ``lambda = 0.9``, ten steps' worth), so at any commit
threshold that keeps wrong commits near 1 % it commits in only 15-30 % of the interactions,
against 89 % with ``lambda = 1``: the default is 1 (the exact posterior), with the prior kept as
the way to favour a primitive.

**Likelihood noise.** The models' own observation noise is tuned for control (chosen by
cross-validation at training, inflated 10-100 x above the tracking noise, and differently per
primitive), which makes every primitive explain every reach and ranks them by their noise
alone. The recognition filters therefore use one common observation noise
``observation_std_m`` (m, data units) for every primitive, so the likelihoods differ by how
well each primitive's prior over hand paths predicts the observed path. The filter that drives
the robot after a commit is the primitive's own, tuned one: it has been fed every observation
of the interaction by the commit, the leading primitive's (once over ``KEEP_UP_PROBABILITY``)
one observation at a time as they come (~0.1 ms each), so the commit replays only what came
before or a change of leader left.

**Commit.** Once ``min_observations`` have been assimilated and a primitive's probability
reaches ``commit_probability``, the recogniser commits to it: from then on only that filter
runs (the others are dropped until :meth:`Recogniser.reset`) and it drives the robot. Until
a commit there is no filter to follow: the node keeps the robot at its rest posture. With
the filter evidence the threshold had to be 1 - 1e-6 for wrong commits of ~1 % (0.99: 17 %,
0.9999: 6 %; the evidence of neighbouring observations is correlated, so the posterior is
over-confident); the reach evidence commits at 0.999 (above).
``stable_samples`` > 1 (:func:`commit_index`) asks the same primitive to stay over the
threshold for that many observations in a row. It does not make commits earlier at equal
safety (``bench/recognition.py --stable``, validation seed 200, 90 leading + 120 following new
partners): the reach evidence rises nearly monotonically, so holding only delays. Following
partners, wrong commits / median commit (fraction of the reach): 0.999 plain 0 % / 0.72;
0.995 held 10 samples 0.83 % / 0.79; 0.99 plain 5 % / 0.50, held 10 1.67 % / 0.70. The
default stays 1 (a plain threshold).
Following the mixture instead would move the arm towards a wrong posture whenever the most
probable primitive is wrong, which at 40 % of the reach is still ~1 interaction in 5.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .filter import BipFilter
from .filter_config import FilterConfig
from .library import PrimitiveLibrary
from .model import BipModel
from .reach import ReachConfig, ReachLikelihood

__all__ = ['RecognitionConfig', 'Recogniser', 'commit_index']

#: a primitive leading with at least this probability has its own filter kept up with the
#: observations before a commit (:meth:`Recogniser._catch_up`; timing only, not the numbers:
#: below it, e.g. the still hand before the reach, no filter is fed twice)
KEEP_UP_PROBABILITY = 0.5


@dataclass(frozen=True)
class RecognitionConfig:
    """Prior, forgetting and commit rule of the recogniser (module doc)."""

    forgetting: float = 1.0              # lambda in (0, 1] (module doc)
    commit_probability: float = 0.999  # commit when a primitive's probability reaches this
    min_observations: int = 5            # ... and at least this many observations were seen
    stable_samples: int = 1              # ... held by the same primitive this many in a row
    prior: tuple[float, ...] | None = None   # per primitive (normalised); None: uniform
    observation_std_m: float | None = 0.01   # likelihood noise (data units); None: each model's
    evidence: str = 'reach'              # 'reach': shape of the path (core.reach); 'filter'
    reach: ReachConfig = ReachConfig()   # the reach likelihood's noise and progress grid
    start_samples: int = 3               # 'reach': y0 is the mean of the first samples
    smoothing_samples: int = 5           # 'reach': y is the mean of the last samples
    arrived_speed_mps: float = 0.08      # 'reach': slower than this over the smoothing window ...
    arrived_distance_m: float = 0.1      # ... this far from y0: the hand arrived (core.reach)

    def validate(self, n: int | None = None) -> None:
        if not (0.0 < self.forgetting <= 1.0):
            raise ValueError(f'forgetting must lie in (0, 1], got {self.forgetting}')
        if not (0.5 < self.commit_probability <= 1.0):
            raise ValueError(f'commit_probability must lie in (0.5, 1], got '
                             f'{self.commit_probability}')
        if self.observation_std_m is not None and not self.observation_std_m > 0:
            raise ValueError('observation_std_m must be > 0 (or None)')
        if int(self.min_observations) < 1:
            raise ValueError('min_observations must be >= 1')
        if int(self.stable_samples) < 1:
            raise ValueError('stable_samples must be >= 1')
        if self.evidence not in ('reach', 'filter'):
            raise ValueError(f"evidence must be 'reach' or 'filter', got {self.evidence!r}")
        if int(self.start_samples) < 1 or int(self.smoothing_samples) < 1:
            raise ValueError('start_samples and smoothing_samples must be >= 1')
        self.reach.validate()
        if self.prior is not None:
            p = np.asarray(self.prior, float)
            if p.ndim != 1 or not np.all(np.isfinite(p)) or np.any(p <= 0):
                raise ValueError('prior must be positive numbers')
            if n is not None and p.size != n:
                raise ValueError(f'prior has {p.size} entries for {n} primitives')


class Recogniser:
    """One filter per primitive of ``library``; :meth:`assimilate` every observation.

    It offers the filter interface bip_node uses (``assimilate``, ``predict``, ``reset``,
    ``phase`` ... ``phase_velocity_std``, ``rollout``), answering for the committed primitive,
    or the most probable one before a commit (``ready`` False: no trajectory yet)."""

    def __init__(self, library: PrimitiveLibrary,
                 filter_config: FilterConfig | Sequence[FilterConfig] | None = None,
                 config: RecognitionConfig | None = None) -> None:
        self.library = library
        self.names = list(library.names)
        n = len(self.names)
        self.config = config or RecognitionConfig()
        self.config.validate(n)
        cfgs = (list(filter_config) if isinstance(filter_config, (list, tuple))
                else [filter_config] * n)
        if len(cfgs) != n:
            raise ValueError(f'{len(cfgs)} filter configs for {n} primitives')
        self.filters = [BipFilter(m, c) for m, c in zip(library.models, cfgs)]
        std = self.config.observation_std_m
        self._lik_filters = self.filters if std is None else [
            BipFilter(_with_observation_noise(m, std), c) for m, c in zip(library.models, cfgs)]
        # log of the Jacobian from each primitive's scaled observation to data units
        self._log_jac = np.array([-float(np.log(m.scale[m.observed_idx]).sum())
                                  for m in library.models])
        self._reach = (ReachLikelihood.from_models(library.models, self.config.reach)
                       if self.config.evidence == 'reach' else None)
        prior = (np.ones(n) if self.config.prior is None
                 else np.asarray(self.config.prior, float))
        self.log_prior = np.log(prior / prior.sum())
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Back to the prior, every filter reset: ready for the next interaction."""
        # the primitives' own filters, when not the likelihood ones, are fed the observations
        # so far as they lead (:meth:`_catch_up`); ``_synced[k]``: how many of ``_seen``
        # filter k has assimilated since its reset (None: it needs a reset first), so only
        # the ones that ran are reset here
        synced = getattr(self, '_synced', None)
        for k, f in enumerate(self.filters):
            if f is not self._lik_filters[k] and (synced is None or synced[k] != 0
                                                   or k == self.committed):
                f.reset()
        for f in self._lik_filters:
            f.reset()
        self._synced: list[int | None] = [0] * len(self.names)
        self._seen: list[tuple[np.ndarray, float]] = []   # (y, dt) before a commit
        self._carry_dt = 0.0
        self.scores = self.log_prior.copy()
        self.last_log_likelihood = np.zeros(len(self.names))
        self.committed: int | None = None
        self.n_observations = 0
        self._run, self._run_k = 0, -1      # observations in a row over the threshold, by whom

    @property
    def probabilities(self) -> np.ndarray:
        """``P(k | observations)`` per primitive (softmax of the scores); after a commit,
        one-hot on the committed primitive."""
        if self.committed is not None:
            p = np.zeros(len(self.names))
            p[self.committed] = 1.0
            return p
        s = self.scores - self.scores.max()
        e = np.exp(s)
        return e / e.sum()

    @property
    def committed_name(self) -> str | None:
        return None if self.committed is None else self.names[self.committed]

    @property
    def filter(self) -> BipFilter | None:
        """The committed primitive's own (tuned) filter, what drives the robot; None before a
        commit."""
        return None if self.committed is None else self.filters[self.committed]

    @property
    def leading(self) -> int:
        """Index of the most probable primitive (the committed one after a commit)."""
        return self.committed if self.committed is not None else int(np.argmax(self.scores))

    @property
    def phase(self) -> float:
        """Phase of the committed filter, else of the most probable primitive."""
        return self._current().phase

    @property
    def ready(self) -> bool:
        """A primitive is committed to: its trajectory may drive the robot."""
        return self.committed is not None

    def _current(self) -> BipFilter:
        """The committed filter, else the most probable primitive's likelihood filter."""
        if self.committed is not None:
            return self.filters[self.committed]
        return self._lik_filters[self.leading]

    @property
    def phase_velocity(self) -> float:
        return self._current().phase_velocity

    @property
    def phase_std(self) -> float:
        return self._current().phase_std

    @property
    def phase_velocity_std(self) -> float:
        return self._current().phase_velocity_std

    def rollout(self, *args, **kwargs):
        """The committed filter's :meth:`BipFilter.rollout`; before a commit there is no
        trajectory to follow (``RuntimeError``: the robot holds its rest posture)."""
        if self.committed is None:
            raise RuntimeError('no primitive committed to yet')
        return self.filters[self.committed].rollout(*args, **kwargs)

    def set_noise(self, phase_accel_noise: float, measurement_noise_scale: float) -> None:
        """New noise of the primitives' own filters (``BipFilter.set_noise``); the likelihood
        filters keep the common ``observation_std_m`` (their phase noise follows)."""
        for f in self.filters:
            f.set_noise(phase_accel_noise, measurement_noise_scale)
        if self.committed is None:      # before a commit: replayed with the new noise
            self._synced = [None if n != 0 else 0 for n in self._synced]
        if self._lik_filters is not self.filters:
            for f in self._lik_filters:
                f.set_noise(phase_accel_noise, 1.0)

    # ------------------------------------------------------------------ filtering
    def predict(self, dt: float) -> None:
        """As :meth:`advance` (the filter interface)."""
        self.advance(dt)

    def advance(self, dt: float) -> None:
        """Predict by ``dt`` s without an observation (a tracking dropout)."""
        if self.committed is not None:
            self.filters[self.committed].predict(dt)
            return
        for f in self._lik_filters:
            f.predict(dt)
        self._carry_dt += dt                 # replayed with the next observation

    def assimilate(self, y_obs: np.ndarray, dt: float) -> int | None:
        """Predict by ``dt`` s and update with one observation (data units, observed order);
        returns the index of the primitive committed to by this observation, else None."""
        y = np.asarray(y_obs, dtype=float).reshape(-1)
        if self.committed is not None:
            self.filters[self.committed].assimilate(y, dt)
            self.n_observations += 1
            return None
        ll = self.last_log_likelihood
        for k, f in enumerate(self._lik_filters):
            f.assimilate(y, dt)
            ll[k] = f.last_log_likelihood + self._log_jac[k]
        self._seen.append((y, self._carry_dt + dt))
        self._carry_dt = 0.0
        if self._reach is not None:
            self.scores = self.log_prior + self._reach_log_likelihood()
        else:
            lam = self.config.forgetting
            self.scores = lam * self.scores + (1.0 - lam) * self.log_prior + ll
        self.n_observations += 1
        k = self._maybe_commit()
        if k is None:                       # spreads the commit's replay over the observations
            lead = self.leading
            if self.probabilities[lead] >= KEEP_UP_PROBABILITY:
                self._catch_up(lead)
        return k

    def _reach_log_likelihood(self) -> np.ndarray:
        """Snapshot evidence of the path so far (``core.reach``): the mean of the last
        ``smoothing_samples`` samples against the mean of the first ``start_samples``."""
        c = self.config
        seen = self._seen
        n0 = min(int(c.start_samples), len(seen))
        y0 = np.mean([y for y, _ in seen[:n0]], axis=0)
        tail = seen[max(n0, len(seen) - int(c.smoothing_samples)):] or seen[-1:]
        window = [y for y, _ in tail]
        y = np.mean(window, axis=0)
        span = sum(dt for _, dt in tail[1:])
        arrived = (len(window) >= 2 and span > 0
                   and float(np.linalg.norm(window[-1] - window[0])) < c.arrived_speed_mps * span
                   and float(np.linalg.norm(y - y0)) > c.arrived_distance_m)
        return self._reach.log_likelihood(y, y0, arrived)

    def _maybe_commit(self) -> int | None:
        """The commit rule of :func:`commit_index`, one observation at a time."""
        k = int(np.argmax(self.scores))
        others = np.delete(self.scores, k) - self.scores[k]
        # P(k) >= c  <=>  sum_j exp(s_j - s_k) <= 1 / c
        above = float(np.exp(others).sum()) + 1.0 <= 1.0 / self.config.commit_probability
        self._run = (self._run + 1 if k == self._run_k else 1) if above else 0
        self._run_k = k if above else -1
        if (self.n_observations >= int(self.config.min_observations)
                and self._run >= int(self.config.stable_samples)):
            self.committed = k
            self._catch_up(k)
            self._seen = []
            return k
        return None

    def _catch_up(self, k: int) -> None:
        """Primitive ``k``'s own (tuned) filter, when it is not its likelihood filter, fed the
        observations of ``_seen`` it has not had yet, in order (after a reset where
        :meth:`set_noise` made it start again): at a commit it has then assimilated every observation of the
        interaction, the same sequence as a one-off replay at the commit (the same numbers),
        but the leading primitive's filter keeps up one observation at a time, so the commit's
        observation (whose trajectory is the first one published) does not pay for the replay.
        A change of the leading primitive, or new noise (:meth:`set_noise`), costs a replay."""
        f = self.filters[k]
        if f is self._lik_filters[k]:
            return
        done = self._synced[k]
        if done is None:
            f.reset()
            done = 0
        for y, dt in self._seen[done:]:
            f.assimilate(y, dt)
        self._synced[k] = len(self._seen)


def commit_index(probabilities: np.ndarray, commit_probability: float,
                 min_observations: int = 5, stable_samples: int = 1) -> int | None:
    """The observation (0-based row of ``probabilities``, (N, K) after each observation) at
    which the commit rule fires: the most probable primitive has had a probability of at least
    ``commit_probability`` on each of the last ``stable_samples`` observations (the same
    primitive on each), and at least ``min_observations`` were seen; None if it never does.
    ``stable_samples = 1`` is a plain threshold. What :class:`Recogniser` does online."""
    p = np.asarray(probabilities, float)
    run, last = 0, -1
    for i, row in enumerate(p):
        k = int(np.argmax(row))
        above = bool(row[k] >= commit_probability)
        run = (run + 1 if k == last else 1) if above else 0
        last = k if above else -1
        if i + 1 >= min_observations and run >= stable_samples:
            return i
    return None


def _with_observation_noise(model: BipModel, std_m: float) -> BipModel:
    """``model`` with the noise of its observed DoFs set to ``std_m`` in data units."""
    from dataclasses import replace
    var = model.noise_var.copy()
    obs = model.observed_idx
    var[obs] = (std_m / model.scale[obs]) ** 2
    return replace(model, noise_var=var)

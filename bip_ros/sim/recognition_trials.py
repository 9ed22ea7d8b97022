"""Recognition on simulated partners: which primitive, how early, how often wrong.

Each trial is one leading partner (``protocol.bip_test_partners``: their own end point in the
interaction's box, a speed, their own pace and reaction delay) performing one interaction in
front of a :class:`~bip_ros.core.recognition.Recogniser`, on the path bip_node runs: hand
samples at 30 Hz through the interaction rules of :mod:`bip_ros.core.interaction` (bip_node's
parameter defaults), the recogniser reset at the start and first fed the pre-start samples.
Only the hand is simulated: a leading partner does not watch the robot, and before a commit
the robot holds its rest posture.

Outcomes are read against the fraction of the reach observed, ``(t - onset) / duration``
(0: the hand starts moving, 1: it arrives): the answer at a fraction is the committed
primitive if there is one by then, else the most probable one (none before the start).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from bip_ros.core.filters import start_intervals, update_interval
from bip_ros.core.interaction import Interaction, InteractionConfig
from bip_ros.core.recognition import Recogniser, commit_index
from bip_ros.params import node_spec
from bip_ros.sim.partner import Partner

__all__ = ['Trial', 'TrialSet', 'node_interaction_config', 'run_trial', 'run_stream',
           'reach_times', 'held_out_trials', 'held_out_follow_trials']


def node_interaction_config() -> InteractionConfig:
    """bip_node's start/end rules at their parameter defaults."""
    return InteractionConfig.from_mapping(node_spec('bip_node').defaults())


@dataclass
class Trial:
    """One partner's interaction and the recogniser's answers over time."""

    truth: str
    speed: str
    onset_s: float                       # the hand starts moving
    duration_s: float                    # reach duration
    t: np.ndarray                        # (N,) times of the assimilated samples
    probabilities: np.ndarray            # (N, K) after each sample
    committed_name: str | None
    commit_s: float | None
    names: list[str] = field(default_factory=list)

    def fraction(self, t: float) -> float:
        return (t - self.onset_s) / self.duration_s

    def answer_at(self, fraction: float) -> str | None:
        """The committed primitive by ``fraction`` of the reach, else the most probable one;
        None before the interaction started."""
        when = self.onset_s + fraction * self.duration_s
        if self.commit_s is not None and self.commit_s <= when + 1e-9:
            return self.committed_name
        k = int(np.searchsorted(self.t, when + 1e-9, side='right')) - 1
        return None if k < 0 else self.names[int(np.argmax(self.probabilities[k]))]

    def recommitted(self, commit_probability: float, min_observations: int = 5,
                    stable_samples: int = 1) -> 'Trial':
        """This trial as a recogniser committing at ``commit_probability`` (held by the same
        primitive for ``stable_samples`` observations, :func:`commit_index`) would have run
        it: exact when the trial was run without commits (before its commit a recogniser's
        probabilities do not depend on the commit rule)."""
        from dataclasses import replace
        k = commit_index(self.probabilities, commit_probability, min_observations,
                         stable_samples)
        if k is None:
            return replace(self, committed_name=None, commit_s=None)
        return replace(self, committed_name=self.names[int(np.argmax(self.probabilities[k]))],
                       commit_s=float(self.t[k]))

    @property
    def commit_fraction(self) -> float | None:
        return None if self.commit_s is None else self.fraction(self.commit_s)


def run_trial(recogniser: Recogniser, partner: Partner, truth: str,
              rules: InteractionConfig | None = None, rate_hz: float = 30.0,
              tail_s: float = 1.5) -> Trial:
    """``partner`` sampled at ``rate_hz`` until ``tail_s`` after its reach ends, through the
    start rules; the recogniser sees every sample from the start on."""
    end = partner.end_time if partner.end_time is not None else 5.0
    t = np.arange(int(np.ceil((end + tail_s) * rate_hz)) + 1) / rate_hz
    hand = np.array([partner.sample(v) for v in t])
    return run_stream(recogniser, t, hand, truth, float(partner.onset_time),
                      partner.duration_s, partner.speed, rules, rate_hz)


def reach_times(t: np.ndarray, hand: np.ndarray, threshold_m: float = 0.02
                ) -> tuple[float, float]:
    """(onset, duration) of the reach in a recorded hand stream: from the first sample
    ``threshold_m`` away from the initial position to the first one within ``threshold_m`` of
    the final position."""
    ok = np.all(np.isfinite(hand), axis=1)
    t, hand = t[ok], hand[ok]
    start, final = hand[:5].mean(0), hand[-15:].mean(0)
    on = int(np.argmax(np.linalg.norm(hand - start, axis=1) > threshold_m))
    arrive = on + int(np.argmax(np.linalg.norm(hand[on:] - final, axis=1) < threshold_m))
    return float(t[on]), max(float(t[arrive] - t[on]), 1e-3)


def run_stream(recogniser: Recogniser, t: np.ndarray, hand: np.ndarray, truth: str,
               onset_s: float, duration_s: float, speed: str = '',
               rules: InteractionConfig | None = None, rate_hz: float = 30.0) -> Trial:
    """Hand samples ``hand`` (N, 3) at times ``t`` through the start rules and the
    recogniser (NaN rows are dropouts)."""
    rules = rules if rules is not None else node_interaction_config()
    it = Interaction(rules)
    ts, probs = [], []
    commit_s, prev = None, None
    for t, y in zip(np.asarray(t, float), np.asarray(hand, float)):
        if not np.all(np.isfinite(y)):
            continue
        if not it.active:
            ev = it.observe(t, tuple(float(v) for v in y), now=t)
            if ev is None or not ev.started:
                continue
            recogniser.reset()
            feed = list(start_intervals(((s, np.asarray(v, float)) for s, v in ev.samples),
                                        rate_hz))
            prev = feed[-1][0] if feed else None
        else:
            feed = [(t, y, 1.0 / rate_hz if prev is None else update_interval(t - prev))]
            prev = t
            it.observe(t, tuple(float(v) for v in y), recogniser.phase, now=t)
        for stamp, v, dt in feed:
            if recogniser.assimilate(v, dt) is not None and commit_s is None:
                commit_s = t                   # decided when the sample arrived
            ts.append(t)
            probs.append(recogniser.probabilities)
    return Trial(truth, speed, onset_s, duration_s,
                 np.asarray(ts), np.asarray(probs).reshape(len(ts), len(recogniser.names)),
                 recogniser.committed_name, commit_s, list(recogniser.names))


@dataclass
class TrialSet:
    """Trials and their summaries."""

    names: list[str]
    trials: list[Trial]

    def recommitted(self, commit_probability: float, min_observations: int = 5,
                    stable_samples: int = 1) -> 'TrialSet':
        """Every trial re-read with another commit rule (:meth:`Trial.recommitted`)."""
        return TrialSet(self.names, [tr.recommitted(commit_probability, min_observations,
                                                    stable_samples) for tr in self.trials])

    def accuracy(self, fractions: Sequence[float]) -> np.ndarray:
        """Share of trials whose answer at each fraction of the reach is right."""
        return np.array([np.mean([tr.answer_at(f) == tr.truth for tr in self.trials])
                         for f in fractions])

    def committed_share(self, fractions: Sequence[float]) -> np.ndarray:
        """Share of trials committed (rightly or not) by each fraction of the reach."""
        return np.array([np.mean([tr.commit_fraction is not None and tr.commit_fraction <= f
                                  for tr in self.trials]) for f in fractions])

    def confusion(self) -> np.ndarray:
        """(K, K + 1) counts: rows the truth, columns the committed primitive, last column
        no commit."""
        k = len(self.names)
        out = np.zeros((k, k + 1), dtype=int)
        for tr in self.trials:
            j = k if tr.committed_name is None else self.names.index(tr.committed_name)
            out[self.names.index(tr.truth), j] += 1
        return out

    @property
    def wrong_commits(self) -> float:
        return float(np.mean([tr.committed_name is not None and tr.committed_name != tr.truth
                              for tr in self.trials]))

    def commit_fractions(self) -> np.ndarray:
        return np.array([tr.commit_fraction for tr in self.trials
                         if tr.commit_fraction is not None])

    def commit_seconds(self) -> np.ndarray:
        """Time from the onset of the reach to the commit (s)."""
        return np.array([tr.commit_s - tr.onset_s for tr in self.trials
                         if tr.commit_s is not None])


def held_out_trials(recogniser: Recogniser, seed: int = 100, n_partners: int = 10,
                    speeds: Sequence[str] = ('fast', 'normal', 'slow'), n_repetitions: int = 2,
                    rules: InteractionConfig | None = None) -> TrialSet:
    """Every interaction of the recogniser's library performed by ``n_partners`` new
    participants (seed ``seed``, named ``N01``...; the training participants are seed 0's
    ``P01``...) at each speed, ``n_repetitions`` times."""
    from bip_ros.sim.protocol import bip_test_partners
    trials = []
    for name in recogniser.names:
        pairs = bip_test_partners(seed=seed, n_trained=0, n_new=n_partners, speeds=speeds,
                                  n_repetitions=n_repetitions, interaction=name, prefix='N')
        for partner, _ in pairs:
            trials.append(run_trial(recogniser, partner, name, rules))
    return TrialSet(list(recogniser.names), trials)


def held_out_follow_trials(recogniser: Recogniser, seed: int = 100, n_partners: int = 10,
                           rules: InteractionConfig | None = None) -> TrialSet:
    """The demonstrations' own protocol on new participants: every interaction's four static
    test trajectories (new end points; speeds fast, normal, slow, normal) with the robot moving
    open loop and ``n_partners`` new participants following it (``protocol.static_test_set``).
    The hand streams are then recognised as in :func:`held_out_trials` (onset and duration
    read off each stream, :func:`reach_times`). Not a deployable scenario (the robot moves
    first), but the one where the test partners behave like the demonstrators."""
    from bip_ros.sim.protocol import Simulator, static_test_set
    sim = Simulator.load(seed)
    trials = []
    for name in recogniser.names:
        recs = static_test_set(seed, n_trained=0, n_new=n_partners,
                               speeds=('fast', 'normal', 'slow', 'normal'), n_repetitions=1,
                               sim=sim, interaction=name, duration_s=8.0)
        for r in recs:
            onset, duration = reach_times(r.hand_t, r.hand)
            trials.append(run_stream(recogniser, r.hand_t, r.hand, name, onset, duration,
                                     r.info.get('speed', ''), rules))
    return TrialSet(list(recogniser.names), trials)

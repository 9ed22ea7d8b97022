"""Is a bag a usable demonstration? :class:`CheckRules` is the one home of the rules (expected
rates, tracking gaps, the muscles whose pressures must be present, duration bounds);
:func:`check_bag` applies them and returns one line per problem (:class:`CheckResult`), never
raising for a bad bag: an unreadable or damaged bag is a problem like the others.

What ``bip-ros bags check`` and ``bip-ros collect`` (after each demonstration) use.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from .errors import BagError, one_line
from .info import GAP_PERIODS, BagInfo, bag_info, find_gaps
from .raw import RawBag
from .read import decode_topic
from .schema import HAND_TOPIC, REFERENCE_TOPIC, STATE_TOPIC, typestore

__all__ = ['TRACKING_TOPIC', 'DEFAULT_RATES_HZ', 'CheckRules', 'CheckResult', 'parse_rate',
           'check_bag']

TRACKING_TOPIC = '/human/tracking'
#: the expected rates of a demonstration bag's streams (tracker_bridge / sim_partner 30 Hz,
#: pam_driver's /pam/state 100 Hz)
DEFAULT_RATES_HZ = {HAND_TOPIC: 30.0, STATE_TOPIC: 100.0}
BOOL = 'std_msgs/msg/Bool'


@dataclass(frozen=True)
class CheckRules:
    """What a demonstration bag must satisfy.

    - every topic of ``rates_hz`` is present with a mean rate of at least
      ``(1 - rate_tolerance)`` x its expected rate;
    - the hand stream (``hand_topic``) has no gap longer than ``max_gap_s`` (and none above
      ``gap_periods`` expected periods is counted but allowed), and ``tracking_topic``, where the
      bag has it, never says False;
    - ``state_topic`` and ``reference_topic`` carry a finite pressure for every muscle of
      ``muscles`` (None: ``config/muscles.yaml``'s names) in every message;
    - the bag lasts between ``min_duration_s`` and ``max_duration_s``.
    """

    rates_hz: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_RATES_HZ))
    rate_tolerance: float = 0.2
    hand_topic: str = HAND_TOPIC
    tracking_topic: str = TRACKING_TOPIC
    state_topic: str = STATE_TOPIC
    reference_topic: str = REFERENCE_TOPIC
    max_gap_s: float = 0.5
    gap_periods: float = GAP_PERIODS
    muscles: Sequence[str] | None = None
    min_duration_s: float = 1.0
    max_duration_s: float = 120.0

    def with_rates(self, rates: Mapping[str, float]) -> 'CheckRules':
        """These rules with ``rates`` (topic -> Hz) replacing or adding expected rates."""
        from dataclasses import replace
        return replace(self, rates_hz={**self.rates_hz, **rates})

    def muscle_names(self) -> list[str]:
        if self.muscles is not None:
            return list(self.muscles)
        from ...params import MuscleSet
        return list(MuscleSet.load().names)


@dataclass
class CheckResult:
    """The problems of one bag (empty: it passed) and its :class:`BagInfo` (None: unreadable)."""

    path: str
    problems: list[str]
    info: BagInfo | None = None

    @property
    def passed(self) -> bool:
        return not self.problems


def parse_rate(text: str) -> tuple[str, float]:
    """``TOPIC=HZ`` (``--expect-rate``) as ``(topic, Hz)``; a relative topic gets a leading /.

    Raises:
        ValueError: not ``TOPIC=HZ`` with a positive rate.
    """
    topic, sep, hz = text.partition('=')
    try:
        rate = float(hz)
    except ValueError:
        rate = float('nan')
    if not sep or not topic.strip() or not (rate > 0 and np.isfinite(rate)):
        raise ValueError(f'--expect-rate {text!r}: expected TOPIC=HZ with HZ > 0')
    return '/' + topic.strip().lstrip('/'), rate


def _rate_problems(info: BagInfo, rules: CheckRules) -> list[str]:
    out = []
    for topic, hz in rules.rates_hz.items():
        t = info.topics.get(topic)
        if t is None or t.count == 0:
            out.append(f'{topic}: missing (expected at {hz:g} Hz)')
        elif not t.rate_hz >= (1.0 - rules.rate_tolerance) * hz:
            got = f'{t.rate_hz:.1f} Hz' if np.isfinite(t.rate_hz) else f'{t.count} message(s)'
            out.append(f'{topic}: {got}, expected {hz:g} Hz (at least '
                       f'{(1.0 - rules.rate_tolerance) * hz:.1f} Hz)')
    return out


def _hand_problems(info: BagInfo, raw: RawBag, rules: CheckRules) -> list[str]:
    out = []
    hand = info.topics.get(rules.hand_topic)
    if hand is None or hand.count == 0:
        if rules.hand_topic not in rules.rates_hz:
            out.append(f'{rules.hand_topic}: missing (no hand in the bag)')
        return out
    ns = np.sort(np.array([n for n, _ in raw.messages[rules.hand_topic]], dtype=np.int64))
    t = (ns - info.start_ns) * 1e-9
    hz = rules.rates_hz.get(rules.hand_topic)
    _, gaps = find_gaps(t, rules.gap_periods, 1.0 / hz if hz else None)
    long = [g for g in gaps if g.length_s > rules.max_gap_s]
    if long:
        worst = max(long, key=lambda g: g.length_s)
        out.append(f'{rules.hand_topic}: {len(long)} tracking gap(s) longer than '
                   f'{rules.max_gap_s:g} s (longest {worst.length_s:.3f} s at '
                   f'{worst.start_s:.3f} s)')
    try:
        _, xyz, _ = decode_topic(raw, rules.hand_topic)
        bad = int(np.sum(~np.all(np.isfinite(xyz), axis=1)))
        if bad:
            out.append(f'{rules.hand_topic}: {bad} sample(s) not finite')
    except BagError as exc:
        out.append(one_line(exc))
    return out


def _tracking_problems(raw: RawBag, rules: CheckRules) -> list[str]:
    topic = rules.tracking_topic
    if topic not in raw.types or raw.types[topic] != BOOL:
        return []
    ts = typestore()
    lost = 0
    for _, data in raw.messages[topic]:
        try:
            lost += not ts.deserialize_cdr(data, BOOL).data
        except Exception as exc:  # noqa: BLE001 - one line per problem
            return [f'{topic}: undecodable message ({one_line(exc)})']
    return [f'{topic}: tracking lost ({lost} message(s) False)'] if lost else []


def _pressure_problems(raw: RawBag, rules: CheckRules) -> list[str]:
    out = []
    muscles = rules.muscle_names()
    for topic in (rules.state_topic, rules.reference_topic):
        if topic not in raw.types or not raw.messages.get(topic):
            out.append(f'{topic}: missing (no pressures)')
            continue
        try:
            _, values, names = decode_topic(raw, topic)
        except BagError as exc:
            out.append(one_line(exc))
            continue
        missing = [m for m in muscles if m not in names]
        if missing:
            out.append(f'{topic}: no pressure for {len(missing)} muscle(s): '
                       f'{", ".join(missing[:5])}{" ..." if len(missing) > 5 else ""}')
        cols = [names.index(m) for m in muscles if m in names]
        bad = ~np.isfinite(values[:, cols]) if cols else np.zeros((0, 0), bool)
        if bad.any():
            first = int(np.argmax(bad.any(axis=1)))
            out.append(f'{topic}: {int(bad.any(axis=1).sum())} message(s) with a pressure not '
                       f'finite (first: message {first}, '
                       f'{muscles[cols[int(np.argmax(bad[first]))]]})')
    return out


def check_bag(path, rules: CheckRules | None = None) -> CheckResult:
    """Check the bag at ``path`` against ``rules`` (default :class:`CheckRules`); one line per
    problem, each starting with what it is about. Never raises for a bad bag."""
    rules = rules or CheckRules()
    try:
        info = bag_info(path, rules.gap_periods)
    except BagError as exc:
        return CheckResult(str(path), [f'unreadable: {one_line(exc)}'])
    raw = info.raw
    assert raw is not None
    problems = []
    if info.recovered:
        problems.append('damaged: read only up to its last complete chunk (a killed recorder?)')
    problems += _rate_problems(info, rules)
    problems += _hand_problems(info, raw, rules)
    problems += _tracking_problems(raw, rules)
    problems += _pressure_problems(raw, rules)
    if not rules.min_duration_s <= info.duration_s <= rules.max_duration_s:
        problems.append(f'duration {info.duration_s:.2f} s outside [{rules.min_duration_s:g}, '
                        f'{rules.max_duration_s:g}] s')
    return CheckResult(str(path), problems, info)

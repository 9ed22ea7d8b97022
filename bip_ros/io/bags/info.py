"""What a bag holds, without ROS: per topic its message type, count, time span, rate and gaps
(:class:`TopicInfo`), and for the bag its duration, ``custom_data`` and whether it was
recovered from damage (:class:`BagInfo`, :func:`bag_info`). What ``ros2 bag info`` shows, plus
rates and gaps; :func:`format_info` is its text.

Times are the messages' log times (receive times for a recorder's bag). A gap is an interval
longer than :data:`GAP_PERIODS` typical periods (the median interval) of its topic.
"""
from __future__ import annotations

import warnings
from array import array
from dataclasses import dataclass, field

import numpy as np

from .errors import BagRecoveryWarning
from .raw import RawBag
from .read import read_raw

__all__ = ['GAP_PERIODS', 'Gap', 'TopicInfo', 'BagInfo', 'find_gaps', 'ArrivalGaps',
           'bag_info', 'format_info']

#: an interval above this many typical periods of a topic is a gap (the recorder's default)
GAP_PERIODS = 3.0


@dataclass(frozen=True)
class Gap:
    """One gap in a topic: it starts ``start_s`` after the bag's start and lasts ``length_s``."""

    start_s: float
    length_s: float


@dataclass
class TopicInfo:
    """One topic of a bag: type, message count, first/last log time (s from the bag's start),
    mean rate (Hz, NaN under 2 messages), typical period (median interval) and its gaps."""

    topic: str
    msgtype: str
    count: int
    first_s: float = float('nan')
    last_s: float = float('nan')
    rate_hz: float = float('nan')
    period_s: float = float('nan')
    gaps: list[Gap] = field(default_factory=list)

    @property
    def longest_gap_s(self) -> float:
        return max((g.length_s for g in self.gaps), default=0.0)


@dataclass
class BagInfo:
    """A bag: its path, start (ns, log time), duration (s), topics, custom_data, and a note
    when it was recovered from damage (empty otherwise)."""

    path: str
    start_ns: int
    duration_s: float
    topics: dict[str, TopicInfo]
    custom_data: dict[str, str]
    recovered: str = ''
    raw: RawBag | None = field(default=None, repr=False)

    @property
    def count(self) -> int:
        return sum(t.count for t in self.topics.values())


def find_gaps(t_s: np.ndarray, periods: float = GAP_PERIODS,
              period_s: float | None = None) -> tuple[float, list[Gap]]:
    """``(typical period, gaps)`` of sorted times ``t_s``: intervals above ``periods`` x the
    period (``period_s``, else the median interval). ``(nan, [])`` under 2 samples."""
    t = np.asarray(t_s, dtype=float)
    if t.size < 2:
        return float('nan'), []
    dt = np.diff(t)
    period = float(np.median(dt)) if period_s is None else float(period_s)
    if not period > 0:
        return period, []
    idx = np.flatnonzero(dt > periods * period)
    return period, [Gap(float(t[i]), float(dt[i])) for i in idx]


class ArrivalGaps:
    """The gaps of one stream while it is recorded: its arrival times (ns, kept for the whole
    bag) judged by :func:`find_gaps`'s rule over all of them, so a recorder's count is what
    :func:`bag_info` later finds in the bag. (A running median over the first intervals is no
    typical period: a start-up burst of near-zero intervals made every later one a "gap".)"""

    def __init__(self, periods: float = GAP_PERIODS) -> None:
        self.periods = float(periods)
        self._ns = array('q')
        self._cache: tuple[int, list[Gap]] = (0, [])

    def reset(self) -> None:
        self._ns = array('q')
        self._cache = (0, [])

    def arrive(self, ns: int) -> None:
        """Record an arrival at ``ns`` (log time)."""
        self._ns.append(int(ns))

    def gaps(self) -> list[Gap]:
        """The gaps so far (start_s from the first arrival)."""
        n = len(self._ns)
        if self._cache[0] != n:
            t = np.sort(np.frombuffer(self._ns, dtype=np.int64, count=n))
            self._cache = (n, find_gaps((t - t[0]) * 1e-9 if n else t, self.periods)[1])
        return self._cache[1]

    @property
    def count(self) -> int:
        return len(self.gaps())

    @property
    def longest_s(self) -> float:
        return max((g.length_s for g in self.gaps()), default=0.0)

    def text(self) -> str:
        return f'{self.count} (longest {self.longest_s:.3f} s)'


def _log_times(raw: RawBag) -> dict[str, np.ndarray]:
    return {topic: np.sort(np.array([ns for ns, _ in msgs], dtype=np.int64))
            for topic, msgs in raw.messages.items()}


def bag_info(path, periods: float = GAP_PERIODS) -> BagInfo:
    """The :class:`BagInfo` of the bag at ``path`` (every topic).

    Raises:
        BagError: missing, not a bag directory, or unreadable (a damaged bag that can be read
        in part is returned with ``recovered`` set instead).
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always', BagRecoveryWarning)
        raw = read_raw(path)
    recovered = '; '.join(str(w.message) for w in caught
                          if issubclass(w.category, BagRecoveryWarning))
    stamps = _log_times(raw)
    nonempty = [s for s in stamps.values() if s.size]
    start = int(min(s[0] for s in nonempty)) if nonempty else 0
    end = int(max(s[-1] for s in nonempty)) if nonempty else 0
    topics: dict[str, TopicInfo] = {}
    for topic in sorted(stamps):
        ns = stamps[topic]
        info = TopicInfo(topic, raw.types.get(topic, '?'), int(ns.size))
        if ns.size:
            t = (ns - start) * 1e-9
            info.first_s, info.last_s = float(t[0]), float(t[-1])
            if ns.size >= 2 and t[-1] > t[0]:
                info.rate_hz = (ns.size - 1) / float(t[-1] - t[0])
            info.period_s, info.gaps = find_gaps(t, periods)
        topics[topic] = info
    return BagInfo(str(path), start, (end - start) * 1e-9, topics, dict(raw.custom_data),
                   recovered, raw)


def _num(x: float, fmt: str) -> str:
    return fmt.format(x) if np.isfinite(x) else '-'


def format_info(info: BagInfo) -> str:
    """``info`` as text: the bag, duration, messages, then one line per topic and the
    custom_data (what ``bip-ros bags info`` prints)."""
    lines = [f'bag:          {info.path}',
             f'duration:     {info.duration_s:.3f} s',
             f'start:        {info.start_ns} ns',
             f'messages:     {info.count}']
    if info.recovered:
        lines.append(f'recovered:    {info.recovered}')
    lines.append('topics:')
    width = max((len(t) for t in info.topics), default=5)
    for t in info.topics.values():
        gaps = (f'{len(t.gaps)} gap(s), longest {t.longest_gap_s:.3f} s' if t.gaps
                else 'no gaps')
        lines.append(f'  {t.topic:<{width}}  {t.msgtype:<32} {t.count:>7} msgs  '
                     f'{_num(t.rate_hz, "{:8.2f}")} Hz  {gaps}')
    lines.append('custom_data:' + ('' if info.custom_data else ' none'))
    for k in sorted(info.custom_data):
        lines.append(f'  {k}: {info.custom_data[k]}')
    return '\n'.join(lines)

"""When an interaction starts and ends: the rules shared by ``bip_node`` and the simulator.

ROS-free and filter-free: the caller owns the BIP filter and the clock, feeds every valid hand
observation to :meth:`Interaction.observe` (with the filter's phase after assimilating it while
an interaction runs) and acts on the :class:`Event` it returns.

Rules (``c`` is the :class:`InteractionConfig`):

- **idle**: the first observation is the initial hand position. An interaction starts
  (``Reason.MOVED``) when the hand is more than ``c.start_threshold_m`` from it, or on
  :meth:`Interaction.request_start` (``Reason.REQUESTED``). The start event carries the
  observations of the last ``c.pre_start_s`` s (the still hand before the reach belongs to
  the demonstrations too): the caller resets its filter and assimilates them first. A jump
  of more than ``c.max_jump_m`` between two observations while idle is a new track: the
  initial position is captured again.
- **active**: the interaction ends
  - ``TRACKING_LOST``: :meth:`Interaction.set_tracking` ``(False)``;
  - ``TRACKING_TIMEOUT``: no valid observation for ``c.tracking_timeout_s`` (checked by
    :meth:`Interaction.tick`, on the receiver's clock);
  - ``COMPLETED``: the phase is >= ``c.end_phase`` and the hand stayed within
    ``c.still_radius_m`` for ``c.end_still_s``;
  - ``MAX_DURATION``: it has run ``c.max_duration_s`` (0: no limit);
  - ``STALLED``: the phase advanced less than ``c.stall_min_progress`` in the last
    ``c.stall_timeout_s`` (0: off), so an interaction never hangs at one phase for ever;
  - ``RESET`` / ``DEACTIVATED``: :meth:`Interaction.reset`.
  After an end the next observation is a new initial position (the next interaction).

Times are seconds on the caller's clock (hand stamps for :meth:`~Interaction.observe`); the
tracking timeout compares :meth:`~Interaction.tick`'s ``now`` with the ``now`` given to the
last :meth:`~Interaction.observe` (default: its stamp), so a tracker whose stamps lag the
receiver does not look lost.
"""
from __future__ import annotations

import collections
import enum
import math
from dataclasses import dataclass, fields
from typing import Mapping, Sequence

__all__ = ['Reason', 'EventKind', 'Event', 'InteractionConfig', 'Interaction']

Point = Sequence[float]


class Reason(str, enum.Enum):
    """Why an interaction started or ended (the value is what logs and diagnostics show)."""

    MOVED = 'moved'
    REQUESTED = 'requested'
    TRACKING_LOST = 'tracking lost'
    TRACKING_TIMEOUT = 'tracking timeout'
    COMPLETED = 'completed'
    MAX_DURATION = 'max duration'
    STALLED = 'stalled'
    RESET = 'reset'
    DEACTIVATED = 'deactivated'


class EventKind(enum.Enum):
    STARTED = 'started'
    ENDED = 'ended'


@dataclass(frozen=True)
class Event:
    """An interaction started or ended at ``t``; ``detail`` is one human-readable phrase.

    ``samples`` (STARTED only): the ``(stamp, xyz)`` observations, oldest first, to assimilate
    right after resetting the filter (the current one included when the hand's movement
    started it)."""

    kind: EventKind
    reason: Reason
    t: float
    detail: str
    samples: tuple[tuple[float, Point], ...] = ()

    @property
    def started(self) -> bool:
        return self.kind is EventKind.STARTED

    @property
    def ended(self) -> bool:
        return self.kind is EventKind.ENDED


@dataclass(frozen=True)
class InteractionConfig:
    """Thresholds of the start/end rules (module doc). No defaults here: the node's parameter
    spec and the simulator's configuration each state theirs."""

    start_threshold_m: float     # hand displacement from the initial position that starts it
    pre_start_s: float           # observations before the start handed to the filter
    max_jump_m: float            # jump between two idle observations = a new track
    tracking_timeout_s: float    # no valid observation this long ends it
    end_phase: float             # from this phase ...
    end_still_s: float           # ... a hand still this long ends it
    still_radius_m: float        # still = within this radius
    max_duration_s: float        # longest interaction; 0: no limit
    stall_timeout_s: float       # phase progress < stall_min_progress this long ends it; 0: off
    stall_min_progress: float    # phase progress that counts as progress

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and v >= 0
                    and not math.isnan(v)):
                raise ValueError(f'InteractionConfig.{f.name} must be a number >= 0, got {v!r}')
        for name in ('start_threshold_m', 'tracking_timeout_s', 'still_radius_m',
                     'max_jump_m'):
            if not getattr(self, name) > 0:
                raise ValueError(f'InteractionConfig.{name} must be > 0')

    @classmethod
    def from_mapping(cls, values: Mapping[str, object]) -> 'InteractionConfig':
        """The fields picked by name from ``values`` (e.g. a node's parameter dict)."""
        return cls(**{f.name: float(values[f.name]) for f in fields(cls)})


def _point(xyz: Point) -> tuple[float, float, float]:
    p = tuple(float(v) for v in xyz)
    if len(p) != 3 or not all(math.isfinite(v) for v in p):
        raise ValueError(f'a hand observation is 3 finite numbers, got {xyz!r}')
    return p  # type: ignore[return-value]


class Interaction:
    """The start/end state machine of one partner's interactions (module doc)."""

    def __init__(self, config: InteractionConfig) -> None:
        self.config = config
        self.count = 0                   # interactions started so far
        self.last_event: Event | None = None
        self._active = False
        self._tracking = True
        self._started_at: float | None = None
        self._last_rx: float | None = None
        self._forget_track()

    # ------------------------------------------------------------------ read-outs
    @property
    def active(self) -> bool:
        """An interaction is running."""
        return self._active

    @property
    def tracking(self) -> bool:
        """The partner is tracked (:meth:`set_tracking`); observations count only then."""
        return self._tracking

    @property
    def started_at(self) -> float | None:
        """Start time of the running interaction (None while idle)."""
        return self._started_at if self._active else None

    @property
    def initial(self) -> tuple[float, float, float] | None:
        """The idle hand position a movement is measured from (None: not captured yet)."""
        return self._initial

    def update_config(self, config: InteractionConfig) -> None:
        """New thresholds from now on (run-time parameter change); the state is kept."""
        self.config = config

    # ------------------------------------------------------------------ inputs
    def observe(self, t: float, xyz: Point, phase: float | None = None,
                now: float | None = None) -> Event | None:
        """One valid hand observation stamped ``t``; ``phase``: the filter's phase after
        assimilating it (needed while active); ``now``: the receiver's clock (default ``t``).
        Ignored while tracking is lost."""
        if not self._tracking:
            return None
        y = _point(xyz)
        self._last_rx = t if now is None else now
        ev = self._observe_active(t, y, phase) if self._active else self._observe_idle(t, y)
        self._prev = y
        return ev

    def tick(self, now: float) -> Event | None:
        """Periodic check (``now`` on the receiver's clock): ends a running interaction whose
        last valid observation is more than ``tracking_timeout_s`` old."""
        if not self._active:
            return None
        c = self.config
        if self._last_rx is None or now - self._last_rx > c.tracking_timeout_s:
            return self._end(now, Reason.TRACKING_TIMEOUT,
                             f'no valid hand for {c.tracking_timeout_s:g} s')
        return None

    def request_start(self, t: float) -> Event | None:
        """Start now (a start request, e.g. the ``~/start`` service); None when one is
        running already or tracking is lost (nothing to follow)."""
        if self._active or not self._tracking:
            return None
        return self._start(t, Reason.REQUESTED, 'on request')

    def set_tracking(self, ok: bool, t: float) -> Event | None:
        """The tracker reports the partner (not) tracked. Lost: a running interaction ends;
        regained: the next observation is a new initial position."""
        was, self._tracking = self._tracking, bool(ok)
        if was and not self._tracking:
            ev = self._end(t, Reason.TRACKING_LOST, 'the tracker lost the partner')
            self._forget_track()
            return ev
        if not was and self._tracking:
            self._forget_track()
        return None

    def reset(self, t: float, reason: Reason = Reason.RESET) -> Event | None:
        """End a running interaction (``reason``) and forget the track: the next observation
        is a new initial position."""
        ev = self._end(t, reason, str(reason.value))
        self._forget_track()
        return ev

    # ------------------------------------------------------------------ rules
    def _forget_track(self) -> None:
        self._initial: tuple[float, float, float] | None = None
        self._prev: tuple[float, float, float] | None = None
        self._buffer: collections.deque = collections.deque()

    def _observe_idle(self, t: float, y: tuple[float, float, float]) -> Event | None:
        c = self.config
        if self._prev is not None and math.dist(y, self._prev) > c.max_jump_m:
            self._initial = None                      # a new track (person re-acquired)
            self._buffer.clear()
        if self._initial is None:
            self._initial = y
        self._buffer.append((t, y))
        while self._buffer and t - self._buffer[0][0] > c.pre_start_s:
            self._buffer.popleft()
        moved = math.dist(y, self._initial)
        if moved > c.start_threshold_m:
            return self._start(t, Reason.MOVED, f'hand moved {moved:.3f} m')
        return None

    def _observe_active(self, t: float, y: tuple[float, float, float],
                        phase: float | None) -> Event | None:
        c = self.config
        if phase is None or not math.isfinite(phase):
            raise ValueError('observe() needs the filter phase while an interaction runs')
        if c.max_duration_s > 0 and t - self._started_at >= c.max_duration_s:
            return self._end(t, Reason.MAX_DURATION, f'ran {t - self._started_at:.1f} s '
                             f'(max_duration_s {c.max_duration_s:g}) at phase {phase:.3f}')
        if self._progress_phase is None or phase >= self._progress_phase + c.stall_min_progress:
            self._progress_phase, self._progress_t = phase, t
        elif c.stall_timeout_s > 0 and t - self._progress_t >= c.stall_timeout_s:
            return self._end(t, Reason.STALLED, f'phase stayed near {phase:.3f} for '
                             f'{t - self._progress_t:.1f} s')
        if self._anchor is None or math.dist(y, self._anchor) > c.still_radius_m:
            self._anchor, self._still_since = y, t
            return None
        if phase >= c.end_phase and t - self._still_since >= c.end_still_s:
            return self._end(t, Reason.COMPLETED, f'phase {phase:.3f}, hand still for '
                             f'{t - self._still_since:.1f} s')
        return None

    def _start(self, t: float, reason: Reason, detail: str) -> Event:
        samples = tuple(self._buffer)
        self._buffer.clear()
        self._active = True
        self._started_at = t
        self._anchor: tuple[float, float, float] | None = None
        self._still_since = t
        self._progress_phase: float | None = None
        self._progress_t = t
        self.count += 1
        self.last_event = Event(EventKind.STARTED, reason, t, detail, samples)
        return self.last_event

    def _end(self, t: float, reason: Reason, detail: str) -> Event | None:
        if not self._active:
            return None
        self._active = False
        self._initial = None
        self._buffer.clear()
        self.last_event = Event(EventKind.ENDED, reason, t, detail)
        return self.last_event

"""The one input pipeline of every subscription, drop counting and JointState validation.

A :class:`GuardedInput` takes one message through flood guard -> validate -> drop (throttled,
counted by reason) or deliver. A node keeps its inputs in one :class:`InputSet`, which creates
the subscriptions and reports the node's one set of input counts (``received <topic>``,
``accepted <topic>``, ``drops <topic>:<reason>``, ``drops total``; published by
:func:`bip_ros.ros.diagnostics.inputs_status`).

Nothing here needs a running ROS graph: a node is only asked for ``get_logger()`` and, in
:meth:`InputSet.subscribe`, ``create_subscription``.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Generic, TypeVar

import numpy as np

from bip_ros.control.validation import (RateGuard, ThrottledCounter, ValidationError,
                                        check_names, check_vector)
from bip_ros.params import MuscleSet

if TYPE_CHECKING:
    from rclpy.node import Node

M = TypeVar('M')
V = TypeVar('V')


class DropLog:
    """Per-(topic, reason) drop counts with one throttled warning per reason and period.

    Keys are ``<topic>:<reason>``; besides the inputs, a node may count its other losses here
    (``valve_io:device``, ``loop:exception``, ``publish:error``).
    """

    def __init__(self, node: 'Node', period_s: float = 2.0) -> None:
        self._node = node
        self._counter = ThrottledCounter(period_s)
        self._lock = threading.Lock()

    def drop(self, topic: str, reason: str, message: str, now: float) -> None:
        key = f'{topic}:{reason}'
        with self._lock:
            log = self._counter.count(key, now)
            n = self._counter.suppressed(key)
            if log:
                self._counter.logged(key)
        if log:
            self._node.get_logger().warning(
                f'dropped {topic} ({reason}): {message}' + (f' [{n} since last report]'
                                                            if n > 1 else ''))

    @property
    def counts(self) -> dict[str, int]:
        with self._lock:
            return dict(self._counter.counts)

    @property
    def total(self) -> int:
        with self._lock:
            return self._counter.total

    def values(self, prefix: str = 'drops ') -> dict[str, int]:
        out = {f'{prefix}{k}': v for k, v in sorted(self.counts.items())}
        out[f'{prefix}total'] = self.total
        return out


@dataclass
class InputCounts:
    """Messages that arrived on one input and messages delivered from it."""

    received: int = 0
    accepted: int = 0


def accept(msg: M) -> M:
    """The validator of inputs without checks: the message itself."""
    return msg


def bool_data(msg: Any) -> bool:
    """The validator of std_msgs/Bool inputs: ``msg.data`` as a bool."""
    return bool(msg.data)


class GuardedInput(Generic[M, V]):
    """One input: flood guard -> ``validate(msg)`` -> drop or ``deliver(value)``.

    Call it with each message (it is the subscription callback). The flood guard
    (:class:`RateGuard`, ``max_rate_hz`` on average, ``burst`` at once; None: no guard)
    drops with reason ``flood``; ``validate`` returns the value to deliver or raises
    :class:`ValidationError`, dropped with its reason. Drops go to ``drops`` as
    ``<topic>:<reason>``. ``clock`` (s) times the guard and the drop log's throttling. Any
    other exception of ``validate`` or ``deliver`` propagates. Returns whether delivered.
    """

    def __init__(self, topic: str, validate: Callable[[M], V], deliver: Callable[[V], Any],
                 drops: DropLog, *, max_rate_hz: float | None = None, burst: int = 1,
                 flood_text: str | None = None, clock: Callable[[], float] = time.monotonic,
                 counts: InputCounts | None = None) -> None:
        self.topic = topic
        self.guard = None if max_rate_hz is None else RateGuard(max_rate_hz, burst)
        self.flood_text = flood_text or (f'above {max_rate_hz:g} messages/s'
                                         if max_rate_hz is not None else '')
        self.counts = counts if counts is not None else InputCounts()
        self.subscription = None        # set by InputSet.subscribe
        self._validate, self._deliver = validate, deliver
        self._drops, self._clock = drops, clock

    @property
    def received(self) -> int:
        return self.counts.received

    @property
    def accepted(self) -> int:
        return self.counts.accepted

    def __call__(self, msg: M) -> bool:
        now = self._clock()
        self.counts.received += 1
        if self.guard is not None and not self.guard.allow(now):
            self._drops.drop(self.topic, 'flood', self.flood_text, now)
            return False
        try:
            value = self._validate(msg)
        except ValidationError as exc:
            self._drops.drop(self.topic, exc.reason, str(exc), now)
            return False
        self.counts.accepted += 1
        self._deliver(value)
        return True


class InputSet:
    """A node's inputs and the one :class:`DropLog` they drop into (``drops``; made here when
    not given). An input added again under the same topic (a lifecycle node configured
    twice) replaces the earlier one and keeps its counts. Subscribed topics are labelled
    (diagnostic and drop keys) by their resolved name (``pam/state`` in namespace ``/arm1``:
    ``/arm1/pam/state``; :meth:`label`); :meth:`received` / :meth:`accepted` take either."""

    def __init__(self, node: 'Node', drops: DropLog | None = None) -> None:
        self.node = node
        self.drops = drops if drops is not None else DropLog(node)
        self._counts: dict[str, InputCounts] = {}
        self._lock = threading.Lock()

    def label(self, topic: str) -> str:
        """The name an input is counted under: ``topic`` resolved in the node's namespace."""
        resolve = getattr(self.node, 'resolve_topic_name', None)
        if callable(resolve):
            try:
                return str(resolve(topic))
            except Exception:  # noqa: BLE001 - an unresolvable name stays as given
                pass
        return topic

    def add(self, topic: str, validate: Callable[[M], V], deliver: Callable[[V], Any],
            **kwargs) -> GuardedInput[M, V]:
        """A :class:`GuardedInput` counted in this set (keywords as GuardedInput's)."""
        with self._lock:
            counts = self._counts.setdefault(topic, InputCounts())
        return GuardedInput(topic, validate, deliver, self.drops, counts=counts, **kwargs)

    def subscribe(self, msg_type, topic: str, qos, *, deliver: Callable[[V], Any],
                  validate: Callable[[M], V] = accept, max_rate_hz: float | None = None,
                  burst: int = 1, flood_text: str | None = None,
                  clock: Callable[[], float] = time.monotonic,
                  **sub_kwargs) -> GuardedInput[M, V]:
        """``node.create_subscription`` with a GuardedInput as the callback (returned, with the
        subscription as its ``subscription``); ``sub_kwargs`` go to create_subscription."""
        gi = self.add(self.label(topic), validate, deliver, max_rate_hz=max_rate_hz, burst=burst,
                      flood_text=flood_text, clock=clock)
        gi.subscription = self.node.create_subscription(msg_type, topic, gi, qos, **sub_kwargs)
        return gi

    def _find(self, topic: str) -> InputCounts | None:
        with self._lock:
            c = self._counts.get(topic)
            return c if c is not None else self._counts.get(self.label(topic))

    def received(self, topic: str) -> int:
        c = self._find(topic)
        return c.received if c is not None else 0

    def accepted(self, topic: str) -> int:
        c = self._find(topic)
        return c.accepted if c is not None else 0

    def values(self) -> dict[str, int]:
        """``received <topic>``, ``accepted <topic>`` (sorted by topic), then the drops:
        ``drops <topic>:<reason>`` and ``drops total``."""
        with self._lock:
            counts = sorted((t, c.received, c.accepted) for t, c in self._counts.items())
        out: dict[str, int] = {}
        for topic, received, accepted in counts:
            out[f'received {topic}'] = received
            out[f'accepted {topic}'] = accepted
        out.update(self.drops.values())
        return out


def joint_values(names, values, muscles: MuscleSet, what: str, lo=None, hi=None) -> np.ndarray:
    """Values of a JointState-like message in muscle order; raises ValidationError.

    Checks, in order: one value per name (``length``), names (``type``/``duplicate``/
    ``unknown``/``missing``), finite numbers (``nonfinite``), ``lo <= v <= hi`` (``range``).
    """
    try:
        vals = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        raise ValidationError('type', f'{what}: positions are not numbers') from None
    if vals.size != len(names):
        raise ValidationError('length', f'{what}: {len(names)} names but {vals.size} positions')
    idx = check_names(names, muscles.names)
    return check_vector(vals[idx], muscles.n, what, lo=lo, hi=hi)

"""One commander per command topic: a second publisher on it is a fault, whatever its stamps.

pam_driver follows ``/pam/reference`` and the smoother ``/bip/trajectory``; each must come
from exactly one publisher (the smoother, bip_node). A peer that adds a publisher could
otherwise out-stamp the real stream (a reference 40 ms ahead makes the real one look
out-of-order). :class:`SingleCommander` asks the ROS graph
(``get_publishers_info_by_topic``) who publishes on the topic; more than one publisher is
a fault naming every one (node, namespace, GID). The nodes check it on a timer and ramp to
safe while it lasts (the driver latches its e-stop, which only an operator resets).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ['Publisher', 'SingleCommander']


@dataclass(frozen=True)
class Publisher:
    """One publisher on a topic, as the ROS graph reports it."""

    node: str
    namespace: str
    gid: str

    @property
    def label(self) -> str:
        ns = self.namespace.rstrip('/')
        return f'{ns}/{self.node} (gid {self.gid})'


def _gid(info: Any) -> str:
    raw = getattr(info, 'endpoint_gid', b'') or b''
    return ''.join(f'{int(b):02x}' for b in raw)


class SingleCommander:
    """Watches that at most one node publishes on ``topic`` (a resolved name)."""

    def __init__(self, node: Any, topic: str) -> None:
        self.node = node
        self.topic = topic
        self.publishers: list[Publisher] = []
        self.fault: str | None = None     # the current fault (one line) or None
        self.faults_seen = 0              # how often a fault started
        self.first_fault: str | None = None

    def check(self) -> str | None:
        """Refresh the publisher list; the fault (one line) while more than one publishes."""
        try:
            infos = self.node.get_publishers_info_by_topic(self.topic)
        except Exception:  # noqa: BLE001 - the context is going away: keep the last verdict
            return self.fault
        self.publishers = [Publisher(i.node_name, i.node_namespace, _gid(i)) for i in infos]
        if len(self.publishers) <= 1:
            self.fault = None
            return None
        text = (f'{len(self.publishers)} publishers on {self.topic}: '
                + ', '.join(p.label for p in self.publishers))
        if self.fault is None:
            self.faults_seen += 1
            self.first_fault = self.first_fault or text
        self.fault = text
        return text

    def status(self) -> dict[str, Any]:
        """Values for ``/diagnostics``."""
        return {'topic': self.topic, 'publishers': len(self.publishers),
                'names': '; '.join(p.label for p in self.publishers) or 'none',
                'faults_seen': self.faults_seen, 'fault': self.fault or 'none'}

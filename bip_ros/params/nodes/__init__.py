"""One :class:`~bip_ros.params.spec.NodeSpec` per node: the only home of parameter defaults."""
from __future__ import annotations

from bip_ros.params.nodes import (bip_node, pam_driver, recorder, replayer, sim_partner,
                                  sim_plant, smoother, tracker_bridge, trajectory_player)
from bip_ros.params.spec import NodeSpec

__all__ = ['NODES', 'node_spec']

#: node name -> its spec, in the order of the data flow
NODES: dict[str, NodeSpec] = {m.SPEC.node: m.SPEC for m in (
    tracker_bridge, sim_partner, bip_node, smoother, pam_driver, sim_plant, recorder,
    replayer, trajectory_player)}


def node_spec(node: str) -> NodeSpec:
    """The spec of ``node`` (``KeyError`` naming the known nodes when there is none)."""
    try:
        return NODES[node.strip('/').split('/')[-1]]
    except KeyError:
        raise KeyError(f'no parameter spec for node {node!r} (known: {", ".join(NODES)})') \
            from None

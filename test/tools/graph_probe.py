"""A small rclpy observer for the ros2tools tests (run as a process on the graph's domain).

    graph_probe.py nodes NAME... [--timeout S]      wait until every node name is in the graph
    graph_probe.py phase [--min 0.95] [--timeout S] [--topic /bip/phase]

Prints one JSON line. ``phase`` accepts both forms of the phase topic: the old
``std_msgs/Float64MultiArray`` (``data[0]`` is the phase; ``layout.dim[0].label`` names the
entries ``phase|...``) and any self-describing message with a field or entry named ``phase``
(e.g. a ``sensor_msgs/JointState`` whose ``name`` holds ``phase``, or a message with a
``phase`` field at any depth). The type is taken from the graph, not assumed.
"""
from __future__ import annotations

import argparse
import json
import sys
import time


def phase_value(msg) -> float | None:
    """The phase carried by ``msg`` (module doc), or None."""
    names = getattr(msg, 'name', None)
    if isinstance(names, (list, tuple)) and 'phase' in names:
        for values in ('position', 'value', 'values', 'data'):
            seq = getattr(msg, values, None)
            if seq is not None and len(seq) > names.index('phase'):
                return float(seq[names.index('phase')])
    layout = getattr(msg, 'layout', None)
    data = getattr(msg, 'data', None)
    if layout is not None and data is not None and len(data):
        labels = layout.dim[0].label.split('|') if layout.dim else []
        idx = labels.index('phase') if 'phase' in labels else 0
        return float(data[idx])
    return _field(msg, 'phase', depth=3)


def _field(msg, wanted: str, depth: int) -> float | None:
    if depth < 0 or not hasattr(msg, 'get_fields_and_field_types'):
        return None
    for name in msg.get_fields_and_field_types():
        value = getattr(msg, name)
        if name == wanted and isinstance(value, (int, float)):
            return float(value)
        found = _field(value, wanted, depth - 1)
        if found is not None:
            return found
    return None


def _spin_until(node, done, timeout: float) -> bool:
    import rclpy

    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if done():
            return True
        rclpy.spin_once(node, timeout_sec=0.2)
    return done()


def cmd_nodes(node, args) -> dict:
    wanted = set(args.names)
    seen: set[str] = set()

    def done():
        seen.update(n.lstrip('/') if not ns.strip('/') else f'{ns.strip("/")}/{n}'
                    for n, ns in node.get_node_names_and_namespaces())
        return wanted <= seen

    ok = _spin_until(node, done, args.timeout)
    return {'ok': ok, 'missing': sorted(wanted - seen)}


def cmd_phase(node, args) -> dict:
    from rosidl_runtime_py.utilities import get_message

    state = {'type': None, 'max': None, 'count': 0, 'sub': None}

    def on_msg(msg):
        value = phase_value(msg)
        state['count'] += 1
        if value is not None:
            state['max'] = value if state['max'] is None else max(state['max'], value)

    def done():
        if state['sub'] is None:
            for name, types in node.get_topic_names_and_types():
                if name == args.topic and types:
                    state['type'] = types[0]
                    state['sub'] = node.create_subscription(get_message(types[0]), args.topic,
                                                            on_msg, 10)
        return state['max'] is not None and state['max'] >= args.min

    ok = _spin_until(node, done, args.timeout)
    return {'ok': ok, 'max_phase': state['max'], 'type': state['type'],
            'messages': state['count']}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='cmd', required=True)
    p = sub.add_parser('nodes')
    p.add_argument('names', nargs='+')
    p.add_argument('--timeout', type=float, default=60.0)
    p = sub.add_parser('phase')
    p.add_argument('--min', type=float, default=0.95)
    p.add_argument('--timeout', type=float, default=90.0)
    p.add_argument('--topic', default='/bip/phase')
    args = parser.parse_args(argv)

    import rclpy

    rclpy.init()
    node = rclpy.create_node(f'graph_probe_{int(time.time() * 1000) % 100000}')
    try:
        result = {'nodes': cmd_nodes, 'phase': cmd_phase}[args.cmd](node, args)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print(json.dumps(result), flush=True)
    return 0 if result['ok'] else 1


if __name__ == '__main__':
    sys.exit(main())

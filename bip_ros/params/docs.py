"""docs/PARAMETERS.md, generated from the node specs.

    python -m bip_ros.params.docs            # rewrite docs/PARAMETERS.md
    python -m bip_ros.params.docs --check    # exit 1 if the committed file is not current
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from bip_ros.params.nodes import NODES
from bip_ros.params.spec import MUSCLES, NodeSpec, ParamSpec

__all__ = ['render', 'docs_path', 'main']

_HEADER = """# Parameters

Generated from the node specs in `bip_ros/params/nodes/` by `python -m bip_ros.params.docs`
(do not edit by hand; a test checks that this file is current).

The shipped parameter files `config/<node>.yaml` hold these defaults (a test checks they
agree); `config/muscles.yaml` is the robot description (27 muscles and their limits, passed
to every node as `/**`) and `config/plant.yaml` the simulated plant with the sources of its
values. Check a parameter file of your own against the specs with
`python -m bip_ros.params.check FILE...`.

Types are ROS 2 parameter types and must match exactly: a `float` parameter needs a decimal
point (`kp: 2.0`, not `kp: 2`). Ranges are inclusive. *Change*: **fixed** = read-only after
start-up; **live** = applied at run time; **next** = accepted at run time, used from the
node's next configure (lifecycle nodes) or restart.
"""


def docs_path() -> Path:
    return Path(__file__).resolve().parents[2] / 'docs' / 'PARAMETERS.md'


def _fmt(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return f"'{value}'"
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_fmt(v) for v in value) + ']'
    return str(value)


def _range(p: ParamSpec) -> str:
    parts = []
    if p.lo is not None or p.hi is not None:
        lo = _fmt(p.lo) if p.lo is not None else ''
        hi = _fmt(p.hi) if p.hi is not None else ''
        parts.append(f'[{lo}, {hi}]' if lo and hi else (f'>= {lo}' if lo else f'<= {hi}'))
    if p.choices:
        parts.append(' \\| '.join(p.choices))
    if p.length is not None:
        parts.append('one per muscle' if p.length == MUSCLES else f'{p.length} entries')
    return '; '.join(parts)


def _change(p: ParamSpec) -> str:
    return 'fixed' if p.read_only else ('live' if p.dynamic else 'next')


def _row(p: ParamSpec) -> str:
    default = '(config/muscles.yaml)' if p.default is None else f'`{_fmt(p.default)}`'
    cells = (f'`{p.name}`', p.type, default, p.unit, _range(p), _change(p),
             p.description.replace('|', '\\|'))
    return '| ' + ' | '.join(cells) + ' |'


def _node_section(spec: NodeSpec) -> list[str]:
    lines = [f'## {spec.node}', '']
    if spec.summary:
        lines += [spec.summary[0].upper() + spec.summary[1:] + '.', '']
    muscles = [p for p in spec if p.length == MUSCLES and p.default is None]
    if muscles:
        lines += ['Also the muscle set (fixed, from `config/muscles.yaml`): '
                  + ', '.join(f'`{p.name}`' for p in muscles) + '.', '']
    lines += ['| Name | Type | Default | Unit | Range | Change | Description |',
              '|---|---|---|---|---|---|---|']
    lines += [_row(p) for p in spec if p not in muscles]
    return lines + ['']


def _muscle_section() -> list[str]:
    spec = NODES['pam_driver']
    lines = ['## Muscle set (all muscle-driven nodes)', '',
             '| Name | Type | Unit | Description |', '|---|---|---|---|']
    lines += [f'| `{p.name}` | {p.type} | {p.unit} | {p.description} |'
              for p in spec if p.length == MUSCLES and p.default is None]
    return lines + ['']


def render() -> str:
    """The whole of docs/PARAMETERS.md."""
    lines = [_HEADER]
    for spec in NODES.values():
        lines += _node_section(spec)
    lines += _muscle_section()
    return '\n'.join(lines).rstrip('\n') + '\n'


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='python -m bip_ros.params.docs', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--check', action='store_true', help='only check the committed file')
    ap.add_argument('--out', type=Path, default=None, help='file to write (default: '
                    'docs/PARAMETERS.md of this checkout)')
    args = ap.parse_args(argv)
    path = args.out or docs_path()
    text = render()
    if args.check:
        current = path.read_text() if path.is_file() else ''
        if current != text:
            print(f'{path} is out of date: run python -m bip_ros.params.docs', file=sys.stderr)
            return 1
        return 0
    path.write_text(text)
    print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

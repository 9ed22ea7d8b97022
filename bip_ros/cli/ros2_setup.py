"""``bip-ros ros2-setup``: make a pip install usable by ``ros2 run`` and ``ros2 launch``.

``ros2 run bip_ros <node>`` and launch_ros look for ``<prefix>/lib/bip_ros/<node>``, where
``<prefix>`` is the entry of ``AMENT_PREFIX_PATH`` that holds the package's ament index
marker (``share/ament_index/resource_index/packages/bip_ros``). colcon puts the node scripts
there (setup.cfg's ``install_scripts``), but ``pip install .`` builds a wheel, and a wheel
install ignores setup.cfg: the nodes land in ``<prefix>/bin`` only. This command writes one
small executable per node into ``<prefix>/lib/bip_ros`` (the same ``main()`` as the console
script, run by this Python) and prints the ``AMENT_PREFIX_PATH`` line to export. The ament
index marker, ``share/bip_ros/{config,launch,...}`` and ``package.xml`` are installed by pip
already (setup.py's data_files).

``make`` / ``make install`` run it after every install; ``pip uninstall bip_ros`` leaves the
wrappers behind (``bip-ros ros2-setup --remove`` deletes them).
"""
from __future__ import annotations

import os
import stat
import sys
from pathlib import Path

from bip_ros.cli.errors import CliError
from bip_ros.paths import PACKAGE

__all__ = ['NODES', 'add_parser', 'cmd_ros2_setup', 'install_wrappers', 'remove_wrappers',
           'wrapper_text']

#: the node executables of the package (setup.py's console scripts of the same names)
NODES = ('tracker_bridge', 'sim_partner', 'bip_node', 'smoother', 'pam_driver', 'sim_plant',
         'recorder', 'replayer', 'trajectory_player')
MARKER = Path('share') / 'ament_index' / 'resource_index' / 'packages' / PACKAGE


def add_parser(sub) -> None:
    p = sub.add_parser('ros2-setup', help='make a pip install serve ros2 run / ros2 launch',
                       description=__doc__.splitlines()[0])
    p.add_argument('--prefix', default=sys.prefix,
                   help='install prefix holding share/bip_ros (default: this Python\'s, '
                        'e.g. the virtual environment)')
    p.add_argument('--remove', action='store_true', help='delete the wrappers instead')
    p.set_defaults(func=cmd_ros2_setup)


def wrapper_text(node: str, python: str) -> str:
    """The executable ``lib/bip_ros/<node>``: runs the node's ``main()`` with ``python``."""
    return (f'#!{python}\n'
            f'"""{node} of bip_ros for ros2 run / launch_ros (written by bip-ros ros2-setup)."""\n'
            'import sys\n'
            f'from bip_ros.ros.nodes.{node} import main\n'
            "if __name__ == '__main__':\n"
            '    sys.exit(main())\n')


def install_wrappers(prefix: Path, python: str = sys.executable) -> list[Path]:
    """Write ``<prefix>/lib/bip_ros/<node>`` for every node (mode 755); the paths written.

    Raises ``FileNotFoundError`` when ``prefix`` holds no ament index marker of bip_ros (the
    package is not installed there, so ``ros2`` would not find the wrappers anyway).
    """
    if not (prefix / MARKER).is_file():
        raise FileNotFoundError(f'{prefix / MARKER} not found: install bip_ros into {prefix} '
                                'first (pip install .)')
    libexec = prefix / 'lib' / PACKAGE
    libexec.mkdir(parents=True, exist_ok=True)
    written = []
    for node in NODES:
        path = libexec / node
        path.write_text(wrapper_text(node, python))
        path.chmod(path.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
        written.append(path)
    return written


def remove_wrappers(prefix: Path) -> list[Path]:
    """Delete the wrappers ``install_wrappers`` wrote (only files it would write)."""
    removed = []
    for node in NODES:
        path = prefix / 'lib' / PACKAGE / node
        if path.is_file() and 'bip-ros ros2-setup' in path.read_text(errors='replace'):
            path.unlink()
            removed.append(path)
    return removed


def cmd_ros2_setup(args) -> int:
    prefix = Path(args.prefix).resolve()
    if args.remove:
        removed = remove_wrappers(prefix)
        print(f'removed {len(removed)} wrappers from {prefix / "lib" / PACKAGE}')
        return 0
    try:
        written = install_wrappers(prefix)
    except (FileNotFoundError, OSError) as exc:
        raise CliError(str(exc)) from None
    print(f'wrote {len(written)} node executables to {written[0].parent}')
    print('for ros2 run / ros2 launch, set:')
    current = os.environ.get('AMENT_PREFIX_PATH', '')
    tail = f':{current}' if current and str(prefix) not in current.split(os.pathsep) else ''
    print(f'  export AMENT_PREFIX_PATH="{prefix}{tail}"')
    return 0

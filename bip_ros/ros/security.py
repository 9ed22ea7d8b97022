"""Is SROS2 security requested, and can this middleware provide it? (docs/sros2/README.md)

With ``ROS_SECURITY_ENABLE=true`` rcl asks the middleware for DDS-Security. The Fast DDS in
the PyPI wheels is built without the security plugins (no ``builtin.PKI-DH``): under
``ROS_SECURITY_STRATEGY=Permissive`` it then runs **unsecured without saying so**, under
``Enforce`` rcl fails with ``error not set``. :func:`security_problem` finds that case before
rclpy starts, so :func:`bip_ros.ros.runtime.run` can say it in one line: under ``Enforce`` the
node refuses to start (exit 2), otherwise it warns that it runs without security.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Iterable, Mapping

__all__ = ['PLUGIN_MARK', 'security_requested', 'enforced', 'fastdds_libraries',
           'has_security_plugins', 'security_problem']

#: the authentication plugin's name, compiled into a Fast DDS built with security
PLUGIN_MARK = b'builtin.PKI-DH'
_LIB_NAMES = ('libfastdds.so', 'libfastrtps.so')


def security_requested(env: Mapping[str, str]) -> bool:
    return env.get('ROS_SECURITY_ENABLE', '').strip().lower() == 'true'


def enforced(env: Mapping[str, str]) -> bool:
    return env.get('ROS_SECURITY_STRATEGY', '').strip() == 'Enforce'


def _search_dirs(env: Mapping[str, str]) -> Iterable[Path]:
    for var in ('LD_LIBRARY_PATH',):
        for d in env.get(var, '').split(os.pathsep):
            if d:
                yield Path(d)
    for prefix in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            yield Path(prefix) / 'lib'
    yield Path(sys.prefix) / 'lib'


def fastdds_libraries(env: Mapping[str, str]) -> list[Path]:
    """The Fast DDS shared libraries the middleware would load (first match per name)."""
    found: list[Path] = []
    for name in _LIB_NAMES:
        for d in _search_dirs(env):
            if (d / name).is_file():
                found.append((d / name).resolve())
                break
    return found


def has_security_plugins(library: Path, chunk: int = 1 << 20) -> bool:
    """Whether ``library`` has the DDS-Security plugins compiled in."""
    tail = b''
    with open(library, 'rb') as fh:
        while True:
            block = fh.read(chunk)
            if not block:
                return False
            if PLUGIN_MARK in tail + block:
                return True
            tail = block[-len(PLUGIN_MARK):]


def security_problem(env: Mapping[str, str] | None = None) -> str | None:
    """None unless security is requested and the Fast DDS found lacks the plugins; then the
    one line to print (what happens under the current strategy)."""
    env = os.environ if env is None else env
    if not security_requested(env):
        return None
    rmw = env.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    if not rmw.startswith('rmw_fastrtps'):
        return None             # another middleware: rcl reports its own failures
    libs = fastdds_libraries(env)
    if not libs or any(has_security_plugins(lib) for lib in libs):
        return None
    what = ('refusing to start (ROS_SECURITY_STRATEGY=Enforce)' if enforced(env) else
            'running WITHOUT security (ROS_SECURITY_STRATEGY is not Enforce)')
    return (f'ROS_SECURITY_ENABLE=true but the Fast DDS in use ({libs[0]}) has no security '
            f'plugins (no builtin.PKI-DH; the PyPI build has none): {what}; see '
            'docs/sros2/README.md')

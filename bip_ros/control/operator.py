"""The operator token: what makes an e-stop reset or a safety-parameter change an operator
action that a process on the ROS domain cannot take alone (docs/SAFETY.md, "Operator actions").

``bip-ros operator unlock`` / ``reset-estop``, run on the robot PC by the account that runs
the driver, writes a random token into a file only that account can read and write (mode
0600, in a directory of mode 0700 it owns: ``$XDG_RUNTIME_DIR/bip_ros/`` or a configured
path). The driver accepts ``~/reset_estop`` and changes of its safety parameters only while
such a token exists, is fresh (at most :data:`TOKEN_MAX_AGE_S` old), is a regular file owned by
the driver's user with no group/other permissions; a reset consumes it (one reset per token).
A peer on the domain can call the service or ``set_parameters`` but cannot create that file.
"""
from __future__ import annotations

import os
import secrets
import stat
import time
from pathlib import Path
from typing import Mapping

__all__ = ['TOKEN_MAX_AGE_S', 'TOKEN_NAME', 'token_path', 'write_token', 'check_token',
           'consume_token', 'remove_token']

#: a token older than this (s) is refused
TOKEN_MAX_AGE_S = 60.0
TOKEN_NAME = 'operator_token'


def token_path(configured: str = '', environ: Mapping[str, str] | None = None) -> Path:
    """Where the token lives: ``configured`` if given, else ``$XDG_RUNTIME_DIR/bip_ros/``,
    else ``/tmp/bip_ros-<uid>/`` (the directory is created 0700 by :func:`write_token`)."""
    if configured:
        return Path(configured)
    env = os.environ if environ is None else environ
    runtime = env.get('XDG_RUNTIME_DIR', '')
    base = Path(runtime) / 'bip_ros' if runtime else Path(f'/tmp/bip_ros-{os.geteuid()}')
    return base / TOKEN_NAME


def _private_dir(path: Path) -> str | None:
    """None when ``path`` is a directory owned by us with no group/other access."""
    try:
        st = os.lstat(path)
    except OSError as exc:
        return f'{path}: {exc.strerror}'
    if not stat.S_ISDIR(st.st_mode):
        return f'{path}: not a directory'
    if st.st_uid != os.geteuid():
        return f'{path}: owned by uid {st.st_uid}, not by this user ({os.geteuid()})'
    if st.st_mode & 0o077:
        return f'{path}: mode {stat.S_IMODE(st.st_mode):04o}, must be 0700'
    return None


def write_token(path: str | Path) -> Path:
    """Write a fresh token to ``path`` (0600; its directory created 0700 and checked).
    Raises ``PermissionError`` when the directory is not private to this user."""
    path = Path(path)
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    why = _private_dir(path.parent)
    if why:
        raise PermissionError(why)
    tmp = path.with_name(f'.{path.name}.{os.getpid()}.{secrets.token_hex(4)}')
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
    try:
        os.write(fd, secrets.token_hex(16).encode() + b'\n')
    finally:
        os.close(fd)
    os.replace(tmp, path)
    return path


def check_token(path: str | Path, max_age_s: float = TOKEN_MAX_AGE_S,
                now: float | None = None) -> tuple[bool, str]:
    """Whether a valid operator token is at ``path``, and why not (module doc)."""
    path = Path(path)
    why = _private_dir(path.parent)
    if why:
        return False, f'no operator token ({why})'
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return False, f'no operator token at {path}'
    except OSError as exc:
        return False, f'operator token {path}: {exc.strerror}'
    if not stat.S_ISREG(st.st_mode):
        return False, f'operator token {path}: not a regular file'
    if st.st_uid != os.geteuid():
        return False, f'operator token {path}: owned by uid {st.st_uid}, not by this user'
    if st.st_mode & 0o077:
        return False, f'operator token {path}: mode {stat.S_IMODE(st.st_mode):04o}, must be 0600'
    if st.st_size == 0:
        return False, f'operator token {path}: empty'
    age = (time.time() if now is None else now) - st.st_mtime
    if age > max_age_s:
        return False, f'operator token {path}: {age:.0f} s old (> {max_age_s:g} s)'
    return True, 'operator token accepted'


def remove_token(path: str | Path) -> bool:
    """Delete the token; whether there was one."""
    try:
        os.unlink(path)
        return True
    except FileNotFoundError:
        return False


def consume_token(path: str | Path, max_age_s: float = TOKEN_MAX_AGE_S) -> tuple[bool, str]:
    """:func:`check_token`, then delete a valid token (one action per token)."""
    ok, why = check_token(path, max_age_s)
    if ok:
        remove_token(path)
    return ok, why

"""Locate the package's shared data (config, bags, models) in a checkout, a pip install or colcon."""
from __future__ import annotations

import os
import re
import sys
from pathlib import Path

PACKAGE = 'bip_ros'


def _has_data(path: Path) -> bool:
    return (path / 'config').is_dir()


def _install_share(module_dir: Path) -> Path | None:
    """``<prefix>/share/bip_ros`` of the install this package lives in
    (``<prefix>/lib/pythonX.Y/{site,dist}-packages/bip_ros``), or None when it is not laid
    out like that (a source checkout, a zip)."""
    site = module_dir.parent
    if site.name not in ('site-packages', 'dist-packages'):
        return None
    lib = site.parent.parent
    if lib.name not in ('lib', 'lib64'):
        return None
    return lib.parent / 'share' / PACKAGE


def share_dir() -> Path:
    """Directory holding ``config/``, ``bags/`` and ``models/``.

    Looked up in order: ``$BIP_ROS_SHARE``; the source checkout this module lives in; the
    ``share/bip_ros`` of the install prefix this module was installed into (colcon:
    ``install/bip_ros/lib/pythonX.Y/site-packages/bip_ros`` ->
    ``install/bip_ros/share/bip_ros``; pip: ``<venv>/share/bip_ros``), so an install never
    reads another install's data; the ament index (the first prefix on
    ``AMENT_PREFIX_PATH`` that has the package); the ``share/bip_ros`` folder of the running
    Python prefix.
    """
    env = os.environ.get('BIP_ROS_SHARE')
    if env:
        return Path(env)
    module_dir = Path(__file__).resolve().parent
    checkout = module_dir.parent
    if (checkout / 'package.xml').is_file() and _has_data(checkout):
        return checkout
    own = _install_share(module_dir)
    if own is not None and _has_data(own):
        return own
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory(PACKAGE))
    except Exception:  # noqa: BLE001 - any failure means "not found"
        pass
    prefix = Path(sys.prefix) / 'share' / PACKAGE
    if _has_data(prefix):
        return prefix
    raise FileNotFoundError(
        'bip_ros share directory not found: set BIP_ROS_SHARE or install the package')


def config_path(name: str) -> Path:
    """Path of ``config/<name>`` (``name`` with or without ``.yaml``)."""
    if not name.endswith('.yaml'):
        name += '.yaml'
    return share_dir() / 'config' / name


def default_model_path() -> Path:
    return share_dir() / 'models' / 'default_model.npz'


def default_trajectory_library() -> Path:
    """The shipped example trajectory library: the simulator's 12 training trajectories."""
    return share_dir() / 'config' / 'trajectories' / 'sim_training.yaml'


def default_bags_dir() -> Path:
    return share_dir() / 'bags'


def natural_key(path: Path) -> list:
    """Sort key that orders ``demo2`` before ``demo10`` (digits compared as numbers)."""
    return [int(part) if part.isdigit() else part.lower()
            for part in re.split(r'(\d+)', Path(path).name)]

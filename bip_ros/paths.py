"""Locate the package's shared data (config, bags, models) in a checkout, a pip install or colcon."""
from __future__ import annotations

import os
import re
import sys
from pathlib import Path

PACKAGE = 'bip_ros'


def share_dir() -> Path:
    """Directory holding ``config/``, ``bags/`` and ``models/``.

    Looked up in order: ``$BIP_ROS_SHARE``; the source checkout this module lives in; the
    ``share/bip_ros`` folder of the running Python prefix (pip, non-editable); the ament index
    (colcon on a ROS install).
    """
    env = os.environ.get('BIP_ROS_SHARE')
    if env:
        return Path(env)
    checkout = Path(__file__).resolve().parent.parent
    if (checkout / 'package.xml').is_file() and (checkout / 'config').is_dir():
        return checkout
    prefix = Path(sys.prefix) / 'share' / PACKAGE
    if (prefix / 'config').is_dir():
        return prefix
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory(PACKAGE))
    except Exception:  # noqa: BLE001 - any failure means "not found"
        pass
    raise FileNotFoundError(
        'bip_ros share directory not found: set BIP_ROS_SHARE or install the package')


def config_path(name: str) -> Path:
    """Path of ``config/<name>`` (``name`` with or without ``.yaml``)."""
    if not name.endswith('.yaml'):
        name += '.yaml'
    return share_dir() / 'config' / name


def default_model_path() -> Path:
    return share_dir() / 'models' / 'default_model.npz'


def default_bags_dir() -> Path:
    return share_dir() / 'bags'


def natural_key(path: Path) -> list:
    """Sort key that orders ``demo2`` before ``demo10`` (digits compared as numbers)."""
    return [int(part) if part.isdigit() else part.lower()
            for part in re.split(r'(\d+)', Path(path).name)]

"""Parameters: the files under ``config/`` read without ROS, and the muscle set.

The only home of parameter defaults (see docs/ARCHITECTURE.md).
"""
from bip_ros.params.loader import ConfigError, MuscleSet, load_params

__all__ = ['ConfigError', 'MuscleSet', 'load_params']

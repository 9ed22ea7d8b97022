"""Parameters: the only home of every node parameter and its default.

- :mod:`bip_ros.params.spec`: ``ParamSpec`` / ``NodeSpec`` and ``validate``;
- :mod:`bip_ros.params.nodes`: one spec per node (``NODES``, ``node_spec``);
- :mod:`bip_ros.params.loader`: reading ROS 2 parameter files without ROS, the muscle set;
- :mod:`bip_ros.params.files`: checking a parameter file against the specs (``check_file``)
  and a node's values without ROS (``load_node``);
- :mod:`bip_ros.params.docs`: docs/PARAMETERS.md, generated from the specs.

Everything here is ROS-free; ``bip_ros.ros.declare`` declares the specs on a node.
"""
from bip_ros.params.files import check_file, check_section, load_node, shipped_files
from bip_ros.params.loader import ConfigError, MuscleSet, load_params, read_param_file
from bip_ros.params.nodes import NODES, node_spec
from bip_ros.params.spec import MUSCLES, NodeSpec, ParamSpec, validate

__all__ = ['ConfigError', 'MuscleSet', 'load_params', 'read_param_file', 'NODES', 'node_spec',
           'MUSCLES', 'NodeSpec', 'ParamSpec', 'validate', 'check_file', 'check_section',
           'load_node', 'shipped_files']

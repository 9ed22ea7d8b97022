"""bip_ros: Bayesian Interaction Primitives for a pneumatic musculoskeletal robot.

Sub-packages, from the bottom layer up (imports only point down; docs/ARCHITECTURE.md):
- ``bip_ros.params``     -- parameter specs of every node (the only home of defaults); no ROS.
- ``bip_ros.core``       -- the BIP algorithm and the interaction rules; no ROS.
- ``bip_ros.io``         -- stamps, resampling, CSV and rosbag2/MCAP bags; no ROS.
- ``bip_ros.control``    -- PID, pressure limits, watchdogs, the ValveIO contract; no ROS.
- ``bip_ros.sim``        -- simulated robot, PAM plant, human partner, the paper's protocols; no ROS.
- ``bip_ros.ros``        -- the ROS 2 layer and the thin rclpy nodes (``bip_ros.ros.nodes``).
- ``bip_ros.graph``      -- the node graph as processes: start, monitor, analyse, plot.
- ``bip_ros.experiment`` -- the paper's experiment in simulation (``bip-ros report``); no ROS.
- ``bip_ros.cli``        -- the ``bip-ros`` command.
"""

__version__ = '0.1.0'

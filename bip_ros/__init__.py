"""bip_ros: Bayesian Interaction Primitives for a pneumatic musculoskeletal robot.

Sub-packages:
- ``bip_ros.core``    -- the BIP algorithm (basis, model, filter, smoother, metrics); no ROS.
- ``bip_ros.io``      -- CSV and rosbag2/MCAP input and output; no ROS.
- ``bip_ros.sim``     -- simulated robot, PAM plant, human partner and the paper's protocols; no ROS.
- ``bip_ros.control`` -- PID, pressure limits and watchdogs for the PAM driver; no ROS.
- ``bip_ros.nodes``   -- thin rclpy nodes over the above.
"""

__version__ = '0.1.0'

<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bip_ros</name>
  <version>0.1.0</version>
  <description>Bayesian Interaction Primitives for live human interaction with a pneumatic musculoskeletal robot (27 PAMs): BIP core, simulator, MCAP bags and a ROS 2 node graph.</description>
  <maintainer email="bip_ros@example.com">bip_ros developers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS client library, launch (launch_scripts/handshake.launch.py) and the package index
       (bip_ros/paths.py finds config/ and models/ through ament_index_python) -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <!-- interfaces the nodes, the monitor and the launch file import (from <pkg>.msg / .srv) -->
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <!-- rclpy.lifecycle (bip_node) uses the lifecycle_msgs services -->
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>

  <!-- Python libraries -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- Bags are written and read without ROS by the pure-Python rosbags package (PyPI
       `rosbags`; rosdep key python3-rosbags-pip, installed by `rosdep install` with pip). -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- The recovery path for damaged bags (bip_ros/io/bags/recover.py) also needs the PyPI
       package `mcap`, and the tests `mcap-ros2-support` (module mcap_ros2). They have no
       apt package; on a robot PC install them with pip into the Python that runs the nodes:
         python3 -m pip install mcap mcap-ros2-support
       (setup.py's install_requires lists both, so `pip install .` brings them too). -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

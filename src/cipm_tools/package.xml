<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cipm_tools</name>
  <version>0.1.0</version>
  <description>The experiment and tooling layer of cipm: walk runner, rosbag2 recorder and bag I/O, report, experiment, offline pipeline and figures.</description>
  <maintainer email="maintainers@cipm.example.org">cipm maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>cipm_core</exec_depend>
  <exec_depend>cipm_msgs_py</exec_depend>
  <exec_depend>cipm_planner</exec_depend>
  <exec_depend>cipm_sim_bridge</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- dask[distributed]: dask and distributed of the same version -->
  <exec_depend>python3-dask-distributed-pip</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

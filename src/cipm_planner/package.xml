<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cipm_planner</name>
  <version>0.1.0</version>
  <description>Online LIPM, CIPM and IPM walking-pattern generation, robot kinematics and the planner and IK nodes.</description>
  <maintainer email="maintainers@cipm.example.org">cipm maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <!-- planner_node and ik_node also import cipm_msgs_py at run time, but cipm_msgs_py
       depends on this package (errors, JOINT_NAMES, WalkTrajectory): declaring both makes a
       cycle that colcon refuses to order. cipm_sim_bridge depends on both. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <test_depend>python3-pybullet-pip</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cipm_bringup</name>
  <version>0.1.0</version>
  <description>Launch file and parameter YAML files of the cipm walk (installed once, from the repository's config/).</description>
  <maintainer email="maintainers@cipm.example.org">cipm maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>cipm_core</exec_depend>
  <exec_depend>cipm_msgs_py</exec_depend>
  <exec_depend>cipm_planner</exec_depend>
  <exec_depend>cipm_sim_bridge</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cipm_core</name>
  <version>0.1.0</version>
  <description>The pure cipm library (no ROS): LIPM, CIPM and IPM walking patterns, the robot model (URDF, kinematics, IK, ZMP), the fairness rule and energy integration.</description>
  <maintainer email="maintainers@cipm.example.org">cipm maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

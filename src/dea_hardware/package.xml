<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dea_hardware</name>
  <version>0.1.0</version>
  <description>The DEA rig's driver: voltage commands to the high-voltage amplifier, laser displacement samples back, behind a ROS-free safety layer; its device links (UDP, serial) and wire protocol, and a device emulator that speaks that protocol over real sockets and pseudo-terminals.</description>
  <maintainer email="maintainers@dea-control.org">DEA control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>dea_interfaces</exec_depend>
  <!-- the plant model the device emulator runs -->
  <exec_depend>dea_plant_sim</exec_depend>
  <exec_depend>python3-serial</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

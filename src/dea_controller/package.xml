<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dea_controller</name>
  <version>0.1.0</version>
  <description>Reference generator and position controllers of a dielectric elastomer actuator: proxy-based sliding-mode control (PBSMC), PID and an open-loop baseline.</description>
  <maintainer email="maintainers@dea-control.org">DEA control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>dea_interfaces</exec_depend>
  <!-- the actuator's topics and the node runtime (ros_io), the plant model for the open-loop
       baseline's static inverse and for the ROS-free closed loop -->
  <exec_depend>dea_plant_sim</exec_depend>
  <!-- the sweep runs its hardware_driver in place of plant_sim with plant:=hardware -->
  <exec_depend>dea_hardware</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- the report's figures -->
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- the recorder's status -->
  <exec_depend>diagnostic_msgs</exec_depend>
  <!-- bags: rosbags and mcap (with mcap-ros2-support for the tests) come from PyPI
       (requirements/requirements.in); rosdep has no key for them that this project has verified -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

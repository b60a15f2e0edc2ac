<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dea_controller</name>
  <version>0.1.0</version>
  <description>Closed-loop position control of a dielectric elastomer actuator. laws/: proxy-based sliding-mode control (PBSMC), PID and an open-loop baseline (ROS-free); loop/: references, the voltage map, the per-sample decision and the ROS-free closed loop; nodes/: the reference generator and the three controller nodes; recording/: the MCAP recorder, bag writer, reader, recovery and playback; analysis/: eq. (17) from bags and live (the tracking monitor), the paper's figures and report, model identification; experiments/: the Table 3 sweep and gain tuning.</description>
  <maintainer email="maintainers@dea-control.org">DEA control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>dea_interfaces</exec_depend>
  <!-- the plant model: the open-loop baseline's static inverse, the ROS-free closed loop,
       identification -->
  <exec_depend>dea_plant_sim</exec_depend>
  <!-- not dea_hardware: the sweep on the rig (plant hardware) starts its hardware_driver if
       installed and says so if not; the controllers themselves never need it -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- the report's figures (analysis/report.py only: the loop's nodes never import it) -->
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- the recorder's and the tracking monitor's status -->
  <exec_depend>diagnostic_msgs</exec_depend>
  <!-- play's /clock -->
  <exec_depend>rosgraph_msgs</exec_depend>
  <!-- the live view's foxglove-sdk comes from PyPI too (requirements/requirements.in) -->
  <!-- bags: rosbags and mcap (with mcap-ros2-support for the tests) come from PyPI
       (requirements/requirements.in); rosdep has no key for them that this project has verified -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dea_interfaces</name>
  <version>0.1.0</version>
  <description>The contract every node of the DEA position-control suite keeps: its messages (displacement, voltage command, reference, controller state; SI units), topic names, QoS and stamp rules (which commands may act), and the node runtime the simulator, the hardware driver and the controllers share (parameters, SCHED_FIFO, signals, stats file, loop timing, BLAS threads).</description>
  <maintainer email="maintainers@dea-control.org">DEA control maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>ament_cmake_python</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>std_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>
  <!-- the node runtime (node_runtime.py, qos.py) -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <!-- loop_timing.py, blas_threads.py -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-threadpoolctl</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>

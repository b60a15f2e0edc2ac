<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dea_plant_sim</name>
  <version>0.1.0</version>
  <description>Simulated planar dielectric elastomer actuator: the paper's eq. (15) with Table 1 (model, integrator), an amplifier limit and a 16-bit laser sensor (plant), ticked in real time or in lockstep by the plant_sim node (its parameters in plant_sim_settings); model identification from open-loop records and the log-space search it shares with gain tuning. Everything but plant_sim_node is ROS-free.</description>
  <maintainer email="maintainers@dea-control.org">DEA control maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>dea_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-threadpoolctl</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

cmake_minimum_required(VERSION 3.8)
project(dea_interfaces)

find_package(ament_cmake REQUIRED)
find_package(ament_cmake_python REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Displacement.msg"
  "msg/VoltageCommand.msg"
  "msg/Reference.msg"
  "msg/ControllerState.msg"
  "msg/TrackingErrors.msg"
  DEPENDENCIES std_msgs
)

# The contract and the node runtime (dea_interfaces/*.py) beside the generated msg module, in
# the Python package rosidl installs. Not ament_python_install_package: rosidl_generator_py
# already calls it for this package name, and a second call is refused (rosidl_python#141).
# Installed after rosidl's rule, so the package's __init__.py (its docstring) replaces the
# empty one rosidl generates.
file(GLOB _python_modules CONFIGURE_DEPENDS "${PROJECT_NAME}/*.py")
install(FILES ${_python_modules} DESTINATION "${PYTHON_INSTALL_DIR}/${PROJECT_NAME}")

# The middleware profile the nodes run with (FASTRTPS_DEFAULT_PROFILES_FILE)
install(FILES config/fastdds_profile.xml DESTINATION share/${PROJECT_NAME}/config)

ament_export_dependencies(rosidl_default_runtime)
ament_package()

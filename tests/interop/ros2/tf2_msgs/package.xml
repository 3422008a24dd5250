<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tf2_msgs</name>
  <version>0.36.0</version>
  <description>
    tf2_msgs/TFMessage for the interop suite only: PyPI has no ros-jazzy-tf2-msgs wheel, so the
    suite builds this one message from its upstream definition (ros2/geometry2, tf2_msgs/msg/
    TFMessage.msg: one field) to decode /tf and /tf_static. Same type name, same definition, so
    the same type hash and wire format as the real package.
  </description>
  <maintainer email="sextant@example.invalid">Sextant</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>geometry_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>

<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tf2_msgs</name>
  <version>0.1.0</version>
  <description>tf2_msgs/msg/TFMessage of ROS 2 Jazzy (the message of /tf and /tf_static), built
    from source for a ROS 2 installed from PyPI wheels, which do not ship tf2_msgs. The message
    definition is the standard one, so its type hash and CDR bytes are the standard ones; the
    package holds only this message (not TF2Error, FrameGraph, LookupTransform).</description>
  <maintainer email="fsw-cell@example.org">fsw_cell developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>builtin_interfaces</depend>
  <depend>geometry_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>

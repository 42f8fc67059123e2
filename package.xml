<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>nnac_ros</name>
  <version>0.1.0</version>
  <description>Neural-network robust adaptive output-feedback control (Mohammad-Hoseini, Farrokhi, Koshkouei) as a ROS 2 node network: reference_node, plant_node, controller_node, recorder_node.</description>
  <maintainer email="nnac-ros@example.invalid">nnac_ros developers</maintainer>
  <license>Apache-2.0</license>

  <!-- The ROS packages the code imports (tests/unit/test_package_xml.py keeps this list complete).
       The Python ones from PyPI (numpy, scipy, mcap, ...) are pyproject.toml's. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <!-- nnac_ros/runtime/env.py: the domain reservation ROS's own tools see -->
  <exec_depend>domain_coordinator</exec_depend>
  <!-- the RMW the nodes were measured with, whose discovery ports nnac_ros/runtime/env.py computes -->
  <exec_depend>rmw_fastrtps_cpp</exec_depend>

  <test_depend>ament_index_python</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

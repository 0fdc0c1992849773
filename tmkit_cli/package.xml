<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tmkit_cli</name>
  <version>0.1.0</version>
  <description>The tmkit command line: plan and check TMKit plan files, talk to the planner and executor nodes, replay, record, render, view in the browser, run the benchmarks.</description>
  <maintainer email="maintainers@tmkit-ros.org">tmkit maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>tmkit_planner</exec_depend>
  <exec_depend>tmkit_executor</exec_depend>
  <exec_depend>tmkit_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-click</exec_depend>
  <exec_depend>python3-rich</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

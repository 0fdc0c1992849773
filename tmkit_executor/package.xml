<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tmkit_executor</name>
  <version>0.1.0</version>
  <description>Executes TMKit task-motion plans on ROS 2: time parameterization, JointState streaming, reparent and action events, online checking (monitor), recording (rosbag2), bag-to-plan recovery, renders and the browser view; controller mode (a ros2_control joint_trajectory_controller, the robot's joint states) and a MuJoCo robot behind that interface.</description>
  <maintainer email="maintainers@tmkit-ros.org">tmkit maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>tmkit_msgs</exec_depend>
  <exec_depend>tmkit_planner</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>control_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <exec_depend>python3-ruamel.yaml</exec_depend>
  <exec_depend>python3-lz4</exec_depend>
  <!-- Python modules without a rosdep key that provides them (the PyPI wheels are the
       ones with Python bindings: Pinocchio, coal, OMPL; example-robot-data ships the
       robot models; MuJoCo simulates the robot of tmkit node sim), installed with pip into the same environment as rclpy:
         pip install pin==4.1.0 coal==3.0.3 ompl==2.0.1 example-robot-data==6.0.0 z3-solver==5.4.1.0 pddl==0.5.1 toppra==0.6.10 numba==0.68.1 up_fast_downward==1.0.0 orjson==3.13.0 rosbags==0.11.9 rich==14.3.4 viser==1.1.1 pycollada==0.9.3 mujoco==3.14.0
       (requirements.txt pins every version; README "Package dependencies"). -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>

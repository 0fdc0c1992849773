cmake_minimum_required(VERSION 3.8)
project(tmkit_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(sensor_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)
find_package(diagnostic_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/PlanOp.msg"
  "msg/TaskMotionPlan.msg"
  "msg/Reparent.msg"
  "msg/ActionEvent.msg"
  "msg/CheckReport.msg"
  "msg/WorldState.msg"
  "srv/PlanTask.srv"
  "srv/CheckPlan.srv"
  "action/ExecutePlan.action"
  "action/PlanTaskMotion.action"
  DEPENDENCIES std_msgs geometry_msgs sensor_msgs trajectory_msgs diagnostic_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()

"""The ROS layer every tmkit node shares (the planner's, the executor's, the CLI's clients).

* :mod:`.interfaces`: topic, service and action names, QoS profiles, stamp <->
  nanosecond conversion, the ``tmkit_msgs/CheckReport`` builder;
* :mod:`.planmsg`: plans and motions <-> ``TaskMotionPlan`` / ``JointTrajectory``;
* :mod:`.worldmsg`: worlds <-> ``tmkit_msgs/WorldState``;
* :mod:`.params`: node parameters, declared from one descriptor table per node;
* :mod:`.nodeutil`: spinning until shutdown, the ``start`` parameter, publishers of a topic;
* :mod:`.sourced`: subscriptions that know the publisher of every message.

The rule: this package imports ROS, ``tmkit_msgs`` and the ROS-free core of
``tmkit_planner`` (the plan, world and scene models) only; it never imports a
node (``tmkit_planner.ros``, ``tmkit_executor``) or the CLI.  Every node's ROS
layer takes names, QoS, conversions and parameter declaration from here, never
from another node's ROS layer (``tests/test_layers.py`` enforces both).

It is a Python package of its own, shipped by the ``tmkit_planner`` ROS package:
its conversions need the planner's core types, and the planner's nodes need it,
so a ROS package of its own would make a dependency cycle between two ROS
packages, which colcon cannot order.
"""

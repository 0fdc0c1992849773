# A set of transforms, each from header.frame_id to child_frame_id at header.stamp: the
# message of /tf and /tf_static (tf2_msgs, ros2/geometry2, Jazzy).
geometry_msgs/TransformStamped[] transforms

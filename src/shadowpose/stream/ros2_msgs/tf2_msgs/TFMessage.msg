# The transforms of one instant (ROS 2's tf2_msgs/TFMessage, on /tf).
geometry_msgs/TransformStamped[] transforms

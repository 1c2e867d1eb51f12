# ROS 2's header: no sequence number.
builtin_interfaces/Time stamp
string frame_id

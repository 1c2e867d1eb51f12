# A transform from the header's frame to child_frame_id, at the header's time.
std_msgs/Header header
string child_frame_id
Transform transform

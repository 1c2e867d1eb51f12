# A point with a reference frame and a time stamp.
std_msgs/Header header
Point point

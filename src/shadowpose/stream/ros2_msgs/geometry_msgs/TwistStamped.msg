# A twist with a reference coordinate frame and a time stamp.
std_msgs/Header header
Twist twist

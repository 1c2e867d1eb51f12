# The ids (bodies, faces, persons …) tracked now, e.g. on /humans/bodies/tracked.
std_msgs/Header header
string[] ids

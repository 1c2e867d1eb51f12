# (Part of visualization_msgs/Marker's definition; shadowpose always leaves it empty.)
std_msgs/Header header
string format
uint8[] data

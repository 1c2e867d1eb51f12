# ROS4HRI (REP-155) hri_msgs/EngagementLevel: on /humans/persons/<id>/engagement_status.
# Fields and constants as in hri_msgs 2.0.0 (ROS 2).
std_msgs/Header header

uint8 UNKNOWN=0
uint8 DISENGAGED=1
uint8 ENGAGING=2
uint8 ENGAGED=3
uint8 DISENGAGING=4

uint8 level

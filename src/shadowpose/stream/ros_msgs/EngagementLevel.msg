# ROS4HRI (REP-155) hri_msgs/EngagementLevel: on /humans/persons/<id>/engagement_status.
# Fields and constants as in hri_msgs 0.9.0 (same md5sum).
Header header

uint8 UNKNOWN=0
uint8 DISENGAGED=1
uint8 ENGAGING=2
uint8 ENGAGED=3
uint8 DISENGAGING=4

uint8 level

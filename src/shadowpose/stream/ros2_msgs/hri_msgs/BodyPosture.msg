# ROS4HRI (REP-155) hri_msgs/BodyPosture: a body's posture, on /humans/bodies/<id>/posture.
# Fields and constants as in hri_msgs 2.0.0 (ROS 2).
std_msgs/Header header

uint8 STANDING = 1
uint8 SITTING = 2
uint8 CROUCHING = 3
uint8 LAYING = 4

uint8 OTHER = 0

uint8 posture

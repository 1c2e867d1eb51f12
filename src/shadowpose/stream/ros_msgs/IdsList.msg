# ROS4HRI (REP-155) hri_msgs/IdsList: the ids of the bodies (faces, persons …) tracked now,
# e.g. on /humans/bodies/tracked. Fields as in hri_msgs 0.9.0 (same md5sum), so nodes built
# against the real package read it.
Header header
string[] ids

# ROS4HRI hri_msgs/NormalizedPointOfInterest2D: a point of the image in [0, 1] x [0, 1]
# (x along the width, y along the height, origin top left) with a confidence c in [0, 1].
float32 x
float32 y
float32 c

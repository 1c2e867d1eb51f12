# ROS4HRI hri_msgs/NormalizedRegionOfInterest2D: a box of the image, on /humans/bodies/<id>/roi.
# (xmin, ymin) is its top-left corner, (xmax, ymax) its bottom-right one, all in [0, 1]
# (divided by the image's width / height); c a confidence in [0, 1].
Header header
float32 xmin
float32 ymin
float32 xmax
float32 ymax
float32 c

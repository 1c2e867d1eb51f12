# A box of the image: (xmin, ymin) top left, (xmax, ymax) bottom right, normalised to [0, 1]; c a confidence.
std_msgs/Header header
float32 xmin
float32 ymin
float32 xmax
float32 ymax
float32 c

# A point of the image, x / width and y / height in [0, 1] (origin top left), c a confidence in [0, 1].
float32 x
float32 y
float32 c

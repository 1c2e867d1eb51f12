# Seconds and nanoseconds since the epoch.
int32 sec
uint32 nanosec

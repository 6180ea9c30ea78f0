std_msgs/Header header

# Wheel positions (counts)
int16 front_left
int16 front_right
int16 rear_left
int16 rear_right

# Conversion factor
float32 COUNTS_PER_REV=125.5

std_msgs/Header header

# Wheel speeds (rad/s)
float32 front_left
float32 front_right
float32 rear_left
float32 rear_right

# Data from an IMU (rad/s, m/s^2). Element 0 of a covariance is -1 when that estimate is absent.
# Sextant reads angular_velocity, expressed in header.frame_id.
std_msgs/Header header
geometry_msgs/Quaternion orientation
float64[9] orientation_covariance
geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance
geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance

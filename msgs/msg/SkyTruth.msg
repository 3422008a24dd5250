# Ground truth of one rendered frame: published by the sky simulator with the same header stamp
# as the frame's sensor_msgs/Image (the stamp is the mid-exposure simulation time).

std_msgs/Header header              # frame_id: the sensor frame of the image
uint64 frame_index                  # 0, 1, 2, ... in publication order
geometry_msgs/Quaternion inertial_from_sensor   # true attitude, (x, y, z, w); maps sensor -> ICRF
geometry_msgs/Vector3 angular_rate_sensor_rad_s # true body rate in the sensor frame
float64 exposure_s
TrueStar[] stars                    # every star brighter than the render limit that lands on the image

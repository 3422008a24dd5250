# Measured star list against truth, for one frame (evaluator output).

std_msgs/Header header
string algorithm
uint32 stars_true                   # true stars brighter than the evaluation limit on the image
uint32 stars_detected               # clean detections
uint32 stars_matched                # true stars found within the match radius
uint32 spurious                     # clean detections with no true star near them
float64 rms_error_px                # root mean square centroid error of the matched stars
float64 mean_error_u_px
float64 mean_error_v_px
float64 rms_magnitude_error

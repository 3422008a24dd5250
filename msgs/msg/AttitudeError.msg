# Estimated attitude against truth, for one frame (evaluator output).

std_msgs/Header header              # the frame's stamp
string algorithm
bool valid                          # false: the estimator gave no solution for this frame
float64 cross_boresight_arcsec      # rotation error about sensor x and y, combined
float64 roll_arcsec                 # rotation error about the boresight (signed)
float64 total_arcsec                # angle of the error rotation
float64 nees                        # error' * inverse(covariance) * error (3 degrees of freedom)
uint32 stars_matched
bool wrong_identification           # a matched catalog id differs from the true star at that position

# One detected and centroided star.

uint32 FLAG_HOT_PIXEL=1
uint32 FLAG_SATURATED=2
uint32 FLAG_MERGED=4
uint32 FLAG_EDGE=8
uint32 FLAG_CENTROID_FAILED=16
uint32 FLAG_FAINT=32
uint32 FLAG_PARTICLE=64

float64 u_px                        # centroid, column (pixel centre convention)
float64 v_px                        # centroid, row
float64[4] covariance_px2           # row-major 2x2 covariance of (u, v), px^2
geometry_msgs/Vector3 direction_sensor   # unit vector in the sensor frame (through the camera model)
float64 flux_dn                     # background-subtracted signal, DN
float64 magnitude                   # instrumental magnitude on the Johnson V scale (NaN if flux <= 0)
float64 snr
uint32 pixel_count                  # pixels in the detection blob
uint32 flags                        # FLAG_* bits; 0 = clean, usable for identification

# The attitude estimator's answer for one frame.

uint8 MODE_NONE=0                   # no solution (valid is false)
uint8 MODE_LOST_IN_SPACE=1
uint8 MODE_TRACKING=2
uint8 ABERRATION_NONE=0             # solved against catalog places
uint8 ABERRATION_ORBIT=1            # corrected with the configured orbit's velocity (plus the Earth's)

std_msgs/Header header              # the frame's stamp; frame_id "icrf"
bool valid
uint8 mode
string algorithm                    # the centroiding algorithm of the star list used
geometry_msgs/Quaternion inertial_from_sensor   # (x, y, z, w): orientation of the sensor frame in ICRF
float64[9] covariance_rad2          # row-major 3x3 covariance of the rotation error, sensor frame (x, y cross-boresight; z roll)
uint32 stars_observed               # clean stars offered to the identifier
uint32[] matched_observation_index  # index into StarObservations.stars of every matched star
uint32[] matched_catalog_id         # the catalog id each matched star was identified as
float64[] residuals_arcsec          # per matched star, observed vs predicted
float64 false_probability           # chance-match probability of a lost-in-space solution (0 when tracking)
float64 solve_time_ms               # wall time of identification + solve (diagnostic only)
uint8 aberration_correction         # ABERRATION_*: which stellar-aberration correction was applied
geometry_msgs/Vector3 aberration_velocity_icrf_m_s  # the observer velocity it used (barycentric, ICRF); zero with ABERRATION_NONE
string invalid_reason               # why valid is false (too few stars, no identification, a body in its exclusion cone); "" when valid
uint32[] planet_observation_index   # index into StarObservations.stars of every detection at a planet's place (environment.planets), never matched to a catalog star
string[] planet_names               # the planet of each (mercury ... neptune), same order

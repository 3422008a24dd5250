# Ground truth of one rendered frame: published by the sky simulator with the same header stamp
# as the frame's sensor_msgs/Image (the stamp is the mid-exposure simulation time).

std_msgs/Header header              # frame_id: the sensor frame of the image
uint64 frame_index                  # 0, 1, 2, ... in publication order
geometry_msgs/Quaternion inertial_from_sensor   # true attitude, (x, y, z, w); maps sensor -> ICRF
geometry_msgs/Vector3 angular_rate_sensor_rad_s # true body rate in the sensor frame
float64 exposure_s
TrueStar[] stars                    # every star brighter than the render limit that lands on the image

# The spacecraft's world (the simulator's [environment]; environment false and the rest zero
# without one). Frames: GCRF (geocentric, ICRF axes) and ICRF; docs/conventions.md.
bool environment
string epoch_utc                    # the frame's instant, ISO 8601 UTC
geometry_msgs/Vector3 position_gcrf_m           # spacecraft position from the Earth's centre
geometry_msgs/Vector3 velocity_gcrf_m_s         # spacecraft velocity relative to the Earth
geometry_msgs/Vector3 aberration_velocity_icrf_m_s  # observer velocity the stars were aberrated by (barycentric); zero: catalog places
float64 sun_angle_deg               # boresight to the Sun's centre
float64 moon_angle_deg              # boresight to the Moon's centre
float64 earth_limb_angle_deg        # boresight to the Earth's limb (with the atmosphere margin); negative: it meets the Earth
bool sun_eclipsed                   # the spacecraft is in the Earth's shadow
uint32 stars_occulted               # stars in the field hidden by the Earth (not rendered)
string excluded_by                  # "sun", "earth" or "moon": the boresight is inside that exclusion cone; "" otherwise

# Detector effects of the frame (zero when off).
float64 particle_flux_per_cm2_s     # the particle flux the frame was exposed to ([radiation]; the SAA's inside it)
bool in_saa                         # the sub-satellite point is inside the South Atlantic Anomaly box
uint32 particle_hits                # particle tracks drawn on the frame
float64 row_time_s                  # rolling-shutter row time (0: global shutter); stars are drawn at their row's instant
float64 dose_krad                   # the detector's ionising dose, krad(Si) (integrated from the flux with radiation.integrate_dose)
uint32 hot_pixels                   # pixels of the fixed pattern that are hot at that dose

# Planets on the image ([environment] planets; empty without an environment). They are not in stars.
TruePlanet[] planets

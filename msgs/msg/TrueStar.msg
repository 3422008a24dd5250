# One catalog star the sky simulator put on the frame (ground truth).
# Pixel convention: the centre of pixel (u, v) is at (u, v); +u right, +v down.

uint32 catalog_id          # Hipparcos number (or the synthetic catalog's id)
float64 u_px               # true mid-exposure centroid, column
float64 v_px               # true mid-exposure centroid, row
float64 magnitude          # catalog Johnson V
float64 flux_dn            # expected total signal, DN (before noise and saturation)
geometry_msgs/Vector3 direction_sensor   # unit vector in the sensor (optical) frame
geometry_msgs/Vector3 direction_catalog_sensor   # catalog (unaberrated) direction by the true attitude; = direction_sensor without aberration

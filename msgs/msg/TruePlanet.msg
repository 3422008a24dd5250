# One planet the sky simulator put on the frame (ground truth; [environment] planets = true).
# Pixel convention: the centre of pixel (u, v) is at (u, v); +u right, +v down.

string name                # mercury, venus, mars, jupiter, saturn, uranus or neptune
float64 u_px               # true mid-exposure centroid, column
float64 v_px               # true mid-exposure centroid, row
float64 magnitude          # Johnson V by the phase laws of Mallama & Hilton (2018)
float64 flux_dn            # expected total signal, DN (before noise and saturation)
geometry_msgs/Vector3 direction_sensor   # unit vector in the sensor frame (the apparent place, aberrated like the stars)
float64 phase_angle_deg    # the angle Sun-planet-spacecraft
float64 distance_au        # spacecraft to planet

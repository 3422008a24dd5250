# Everything the centroider measured on one frame.

std_msgs/Header header              # the image's header (stamp and frame_id copied)
string algorithm                    # centroiding algorithm name (cog_threshold, cog, iwcog, iwc, iwc_threshold, gauss_fit, fast_gauss)
float64 background_dn               # median background level over the frame
float64 noise_dn                    # median background noise
uint64 frames_dropped               # frames this centroider skipped or never got since it started (overload)
float64 processing_time_ms          # wall time spent on this frame (diagnostic only)
StarObservation[] stars

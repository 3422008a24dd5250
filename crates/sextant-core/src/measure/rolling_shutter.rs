//! Rolling-shutter compensation: every star's direction brought to the frame's stamp.
//!
//! With a rolling shutter row `v` is exposed at `stamp + (v − (height − 1)/2) · row_time_s`
//! (`crate::sim::frame::FrameModel::row_time_s` is the simulator's side of the convention). A
//! sensor turning at `ω` (sensor frame, rad/s: a gyro's, or the previous solutions' rate) sees a
//! fixed star at `d(t) = d(stamp) − (ω × d)·t`; so a star measured at direction `d` on row `v`
//! was at `d + (ω × d)·Δt` at the stamp, `Δt` its row's delay. Without the correction a turning
//! scene is sheared: at 2°/s and 30 µs per row the default camera's solutions are off by
//! ~140″ (median, mostly roll; `tests/integration/rolling_shutter.rs`).

use crate::camera::Camera;
use crate::measure::identify::Observed;
use nalgebra::Vector3;

/// Bring `observed` (measured on a frame read out at `row_time_s` per row by `camera`) to the
/// frame's stamp for a sensor turning at `rate_sensor_rad_s`. A zero row time or rate, or a
/// direction the camera cannot project, leaves the observation as it is.
pub fn deskew(observed: &mut [Observed], camera: &Camera, row_time_s: f64, rate_sensor_rad_s: [f64; 3]) {
    let omega = Vector3::from(rate_sensor_rad_s);
    if !(row_time_s > 0.0) || omega.norm() == 0.0 || !omega.iter().all(|w| w.is_finite()) {
        return;
    }
    let row_mid = (f64::from(camera.height_px) - 1.0) / 2.0;
    for o in observed {
        let Some([_, v]) = camera.project(&o.direction_sensor) else { continue };
        let dt = (v - row_mid) * row_time_s;
        o.direction_sensor = (o.direction_sensor + omega.cross(&o.direction_sensor) * dt).normalize();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A direction moved by the sensor's turn over its row's delay comes back to where it was.
    #[test]
    fn deskew_undoes_the_row_delay() {
        let cam = Camera::default();
        let omega = Vector3::new(0.01, -0.02, 0.005);
        let at_stamp = cam.unproject([300.0, 900.0]).unwrap().into_inner();
        // Where the detector sees it: at its row's instant (found as the simulator does).
        let mut seen = at_stamp;
        for _ in 0..4 {
            let v = cam.project(&seen).unwrap()[1];
            seen = (at_stamp - omega.cross(&at_stamp) * ((v - 511.5) * 30e-6)).normalize();
        }
        let mut obs = [Observed { direction_sensor: seen, sigma_rad: 1e-5, flux: 100.0 }];
        deskew(&mut obs, &cam, 30e-6, omega.into());
        let before = seen.angle(&at_stamp).to_degrees() * 3600.0;
        let after = obs[0].direction_sensor.angle(&at_stamp).to_degrees() * 3600.0;
        assert!(before > 10.0 && after < 0.05, "{before}\" -> {after}\"");
        let mut same = [Observed { direction_sensor: seen, sigma_rad: 1e-5, flux: 100.0 }];
        deskew(&mut same, &cam, 0.0, omega.into());
        assert_eq!(same[0].direction_sensor, seen);
    }
}

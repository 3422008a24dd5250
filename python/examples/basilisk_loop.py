# %% [markdown]
# # Basilisk in the loop: a slew and a hold on Sextant's star tracker
#
# A rigid spacecraft in Basilisk (https://hanspeterschaub.info/basilisk), MRP feedback control
# (`mrpFeedback`) on the tracking error to an inertial target (`inertial3D`,
# `attTrackingError`), torques applied directly (`extForceTorque`). The attitude the controller
# sees comes, frame by frame in lockstep, from Sextant's image-level chain through the Python
# package: the true attitude and body rate are rendered into a star-tracker frame (the sensor is
# the body frame, boresight +z), its stars detected, identified lost in space and the attitude
# solved. The same scenario then runs with Basilisk's own `starTracker` module (the true attitude
# plus Gaussian noise), set to the accuracy Sextant's measurements had in the hold, and the two
# closed-loop pointing errors are compared.
#
#     python python/examples/basilisk_loop.py OUT.png [--duration-s 300]
#
# Needs `bsk` (Basilisk, 2.12.1 tested, CPython 3.11) beside the `sextant` wheel.

# %%
from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np
from Basilisk.architecture import messaging
from Basilisk.fswAlgorithms import attTrackingError, inertial3D, mrpFeedback
from Basilisk.simulation import extForceTorque, spacecraft, starTracker
from Basilisk.utilities import RigidBodyKinematics as rbk
from Basilisk.utilities import SimulationBaseClass, macros

import sextant

ARCSEC = math.radians(1.0 / 3600.0)

# %% Frames and conversions. Basilisk: sigma_BN is the MRP of [BN] (v_B = [BN] v_N). Sextant:
# inertial_from_sensor is the rotation R with v_N = R v_S, as a quaternion (x, y, z, w); the
# sensor frame is the body frame here, so R = [BN]^T.


def quat_xyzw_from_dcm(r: np.ndarray) -> tuple[float, float, float, float]:
    """The unit quaternion (x, y, z, w), w >= 0, of the rotation matrix `r`."""
    t = np.trace(r)
    if t > 0.0:
        s = 2.0 * math.sqrt(1.0 + t)
        w, x, y, z = 0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q = [0.0, 0.0, 0.0]
        q[i] = 0.25 * s
        q[j] = (r[j, i] + r[i, j]) / s
        q[k] = (r[k, i] + r[i, k]) / s
        w = (r[k, j] - r[j, k]) / s
        x, y, z = q
    if w < 0.0:
        x, y, z, w = -x, -y, -z, -w
    n = math.sqrt(x * x + y * y + z * z + w * w)
    return (x / n, y / n, z / n, w / n)


def dcm_from_quat_xyzw(q) -> np.ndarray:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def sigma_from_ra_dec_roll(ra_deg: float, dec_deg: float, roll_deg: float) -> np.ndarray:
    """Basilisk's sigma_BN for a body whose +z points at (RA, Dec) with Sextant's roll."""
    _, truth = sextant.render(ra_deg, dec_deg, roll_deg, mag_limit=-10.0)
    r_nb = dcm_from_quat_xyzw(truth["inertial_from_sensor_xyzw"])
    return np.array(rbk.C2MRP(r_nb.T))


def axis_errors_arcsec(c_bn_true: np.ndarray, c_bn_est: np.ndarray) -> np.ndarray:
    """The estimate's error as a rotation vector in the body frame (x, y cross-boresight, z
    roll), arcsec."""
    d = c_bn_est @ c_bn_true.T  # [B_est B_true]
    return np.array(rbk.C2PRV(d)) / ARCSEC


# %% The scenario.
INERTIA = [900.0, 0.0, 0.0, 0.0, 800.0, 0.0, 0.0, 0.0, 600.0]  # kg m^2
START = (83.8, -1.2, 0.0)  # Orion's belt
TARGET = (86.8, -1.2, 0.0)  # 3 degrees east: the slew
SLEW_AT_S = 10.0  # hold the start, then slew and hold the target
CONTROL_DT_S = 0.1  # Basilisk dynamics and flight software
MEASURE_DT_S = 0.5  # one star-tracker frame every 0.5 s (2 Hz), held in between


def run(source: str, duration_s: float, noise_arcsec=None, seed: int = 1) -> dict:
    """The closed loop with the attitude from `source`: "sextant" (frames through the chain) or
    "basilisk" (its starTracker with per-axis noise `noise_arcsec`, x, y, roll). Returns time
    series: t, true pointing error to the reference (arcsec), the measurement's error, and
    validity."""
    sim = SimulationBaseClass.SimBaseClass()
    proc = sim.CreateNewProcess("dyn")
    step_ns = macros.sec2nano(CONTROL_DT_S)
    proc.addTask(sim.CreateNewTask("task", step_ns))

    sc = spacecraft.Spacecraft()
    sc.ModelTag = "sc"
    sc.hub.mHub = 750.0
    sc.hub.IHubPntBc_B = [[INERTIA[0], 0, 0], [0, INERTIA[4], 0], [0, 0, INERTIA[8]]]
    sigma0 = sigma_from_ra_dec_roll(*START)
    sc.hub.sigma_BNInit = [[float(v)] for v in sigma0]
    sc.hub.omega_BN_BInit = [[0.0], [0.0], [0.0]]
    sim.AddModelToTask("task", sc)

    torque = extForceTorque.ExtForceTorque()
    torque.ModelTag = "torque"
    sc.addDynamicEffector(torque)
    sim.AddModelToTask("task", torque)

    ref = inertial3D.inertial3D()
    ref.ModelTag = "ref"
    ref.sigma_R0N = [float(v) for v in sigma0]
    sim.AddModelToTask("task", ref)

    nav_msg = messaging.NavAttMsg()
    err = attTrackingError.attTrackingError()
    err.ModelTag = "err"
    err.attNavInMsg.subscribeTo(nav_msg)
    err.attRefInMsg.subscribeTo(ref.attRefOutMsg)
    sim.AddModelToTask("task", err)

    veh = messaging.VehicleConfigMsgPayload()
    veh.ISCPntB_B = INERTIA
    veh_msg = messaging.VehicleConfigMsg().write(veh)
    ctrl = mrpFeedback.mrpFeedback()
    ctrl.ModelTag = "mrpFeedback"
    # About 0.3 rad/s natural frequency and 0.9 damping for this inertia (an MRP is a quarter of
    # the angle): the 3° slew is down to arcseconds ~35 s after it starts, at under 0.5°/s (stars
    # smear ~2 px in the 0.1 s exposure).
    ctrl.K = 324.0
    ctrl.P = 486.0
    ctrl.Ki = -1.0  # no integral term
    ctrl.guidInMsg.subscribeTo(err.attGuidOutMsg)
    ctrl.vehConfigInMsg.subscribeTo(veh_msg)
    torque.cmdTorqueInMsg.subscribeTo(ctrl.cmdTorqueOutMsg)
    sim.AddModelToTask("task", ctrl)

    st = None
    if source == "basilisk":
        st = starTracker.StarTracker()
        st.ModelTag = "starTracker"
        # Noise on the MRP of the error: an MRP is a quarter of the rotation angle.
        p = np.diag([n * ARCSEC / 4.0 for n in noise_arcsec])
        st.PMatrix = p.tolist()
        st.walkBounds = [1e9, 1e9, 1e9]
        st.scStateInMsg.subscribeTo(sc.scStateOutMsg)
        sim.AddModelToTask("task", st)
    elif source != "sextant":
        raise ValueError(f"source {source!r}: 'sextant' or 'basilisk'")

    solver = sextant.Solver() if source == "sextant" else None
    # The first measurement: the truth at t = 0 (the loop starts locked).
    nav = messaging.NavAttMsgPayload()
    nav.sigma_BN = [float(v) for v in sigma0]
    nav.omega_BN_B = [0.0, 0.0, 0.0]
    nav_msg.write(nav, 0)
    sim.InitializeSimulation()

    sigma_target = sigma_from_ra_dec_roll(*TARGET)
    out = {"t": [], "pointing_arcsec": [], "meas_err_arcsec": [], "valid": []}
    n_steps = int(round(duration_s / MEASURE_DT_S))
    last_sigma = np.array(sigma0)
    for k in range(1, n_steps + 1):
        t = k * MEASURE_DT_S
        if t > SLEW_AT_S and not out.get("slewed"):
            ref.sigma_R0N = [float(v) for v in sigma_target]
            out["slewed"] = True
        sim.ConfigureStopTime(macros.sec2nano(t))
        sim.ExecuteSimulation()
        state = sc.scStateOutMsg.read()
        c_bn = np.array(rbk.MRP2C(state.sigma_BN))
        omega = [float(v) for v in state.omega_BN_B]
        valid = True
        if source == "sextant":
            q = quat_xyzw_from_dcm(c_bn.T)
            image, truth = sextant.render(
                inertial_from_sensor_xyzw=q, seed=seed, frame_index=k, rate_sensor_rad_s=tuple(omega)
            )
            stars = sextant.detect(image, model_toml=truth["model_toml"])
            sol = solver.solve(stars)
            valid = bool(sol["valid"])
            if valid:
                c_bn_meas = dcm_from_quat_xyzw(sol["inertial_from_sensor_xyzw"]).T
                last_sigma = np.array(rbk.C2MRP(c_bn_meas))
        else:
            meas = st.sensorOutMsg.read()
            c_bn_meas = np.array(rbk.EP2C(meas.qInrtl2Case))
            last_sigma = np.array(rbk.C2MRP(c_bn_meas))
        nav.sigma_BN = [float(v) for v in last_sigma]
        nav.omega_BN_B = omega  # a perfect gyro for the rate term
        nav_msg.write(nav, macros.sec2nano(t))
        c_bn_meas = np.array(rbk.MRP2C(last_sigma))
        c_rn = np.array(rbk.MRP2C(ref.sigma_R0N))
        pointing = np.linalg.norm(np.array(rbk.C2PRV(c_bn @ c_rn.T))) / ARCSEC
        out["t"].append(t)
        out["pointing_arcsec"].append(float(pointing))
        out["meas_err_arcsec"].append(axis_errors_arcsec(c_bn, c_bn_meas).tolist())
        out["valid"].append(valid)
    out.pop("slewed", None)
    return out


def hold_stats(out: dict, after_s: float) -> dict:
    """RMS pointing error and per-axis measurement error after `after_s` (the settled hold)."""
    t = np.array(out["t"])
    m = t >= after_s
    p = np.array(out["pointing_arcsec"])[m]
    e = np.array(out["meas_err_arcsec"])[m]
    return {
        "pointing_rms_arcsec": float(np.sqrt(np.mean(p**2))),
        "pointing_max_arcsec": float(np.max(p)),
        "meas_rms_arcsec": [float(v) for v in np.sqrt(np.mean(e**2, axis=0))],
        "valid_fraction": float(np.mean(np.array(out["valid"])[m])),
    }


def basilisk_setting_for(target_arcsec, a) -> list:
    """The starTracker noise setting that gives measurement errors of `target_arcsec` (x, y,
    roll RMS) in this loop: measured with a unit setting, then scaled (the noise is Gaussian, so
    its RMS is linear in the setting)."""
    unit = hold_stats(run("basilisk", a.duration_s, noise_arcsec=[1.0, 1.0, 1.0]), a.settled_after_s)
    return [t / u for t, u in zip(target_arcsec, unit["meas_rms_arcsec"])]


# %% Both loops, the comparison and the plot.
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("out_png")
    ap.add_argument("--duration-s", type=float, default=300.0)
    ap.add_argument("--settled-after-s", type=float, default=80.0)
    ap.add_argument("--json", help="write the numbers here")
    a = ap.parse_args(argv)
    with_sextant = run("sextant", a.duration_s)
    s_stats = hold_stats(with_sextant, a.settled_after_s)
    noise = s_stats["meas_rms_arcsec"]
    with_basilisk = run("basilisk", a.duration_s, noise_arcsec=basilisk_setting_for(noise, a))
    b_stats = hold_stats(with_basilisk, a.settled_after_s)
    summary = {"sextant": s_stats, "basilisk_star_tracker": b_stats, "noise_arcsec": noise}
    print(
        f"hold after {a.settled_after_s:.0f} s: pointing RMS {s_stats['pointing_rms_arcsec']:.2f}\" with Sextant in the loop "
        f"(measurement RMS x/y/roll {noise[0]:.2f}/{noise[1]:.2f}/{noise[2]:.2f}\", {100 * s_stats['valid_fraction']:.0f} % of frames solved), "
        f"{b_stats['pointing_rms_arcsec']:.2f}\" with Basilisk's starTracker at that noise "
        f"(its measurement RMS {b_stats['meas_rms_arcsec'][0]:.2f}/{b_stats['meas_rms_arcsec'][1]:.2f}/{b_stats['meas_rms_arcsec'][2]:.2f}\")"
    )
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"summary": summary, "sextant": with_sextant, "basilisk": with_basilisk}, f)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for out, label in ((with_sextant, "Sextant image chain"), (with_basilisk, "Basilisk starTracker (same noise)")):
        ax[0].semilogy(out["t"], np.maximum(out["pointing_arcsec"], 1e-3), label=label)
        ax[1].plot(out["t"], np.linalg.norm(np.array(out["meas_err_arcsec"]), axis=1), label=label, lw=0.8)
    ax[0].axvline(SLEW_AT_S, color="grey", ls=":", lw=1)
    ax[0].set_ylabel("true pointing error to the reference [arcsec]")
    ax[0].set_title("MRP feedback, a 3° slew at 10 s and a hold: the star tracker in the loop")
    ax[0].legend()
    ax[1].set_ylabel("measurement error [arcsec]")
    ax[1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(a.out_png, dpi=110)
    print(f"wrote {a.out_png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

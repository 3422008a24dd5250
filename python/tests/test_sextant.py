"""The wheel against numpy, from outside: render, detect, centroid, solve and their errors.

Run by launch-scripts/test on the wheel maturin builds (docs/python.md):
    python -m pytest python/tests
"""

import math
import threading

import numpy as np
import pytest

import sextant


def _quat_angle_arcsec(a, b):
    dot = abs(sum(x * y for x, y in zip(a, b)))
    return 2.0 * math.degrees(math.acos(min(1.0, dot))) * 3600.0


def test_render_gives_a_uint16_frame_and_its_truth_on_the_image():
    image, truth = sextant.render(83.8, -1.2, 0.0, seed=3)
    assert image.dtype == np.uint16 and image.shape == (1024, 1024)
    n = len(truth["catalog_id"])
    assert n > 20 and truth["direction_sensor"].shape == (n, 3)
    assert np.all((truth["x_px"] >= -0.5) & (truth["x_px"] < 1023.5))
    # The brightest star is bright on the image, near its truth.
    b = int(np.argmin(truth["magnitude"]))
    u, v = int(round(truth["x_px"][b])), int(round(truth["y_px"][b]))
    assert image[v, u] > 200
    # Same seed, same bytes; another frame index, other noise.
    again, _ = sextant.render(83.8, -1.2, 0.0, seed=3)
    other, _ = sextant.render(83.8, -1.2, 0.0, seed=3, frame_index=1)
    assert np.array_equal(image, again) and not np.array_equal(image, other)


def test_detections_match_the_truth_within_their_covariance():
    image, truth = sextant.render(83.8, -1.2, 0.0, seed=4)
    stars = sextant.detect(image, algorithm="gauss_fit", model_toml=truth["model_toml"])
    assert stars["camera"] == "given"
    clean = stars["flags"] == 0
    assert clean.sum() > 20
    assert stars["covariance_px2"].shape == (len(stars["flags"]), 2, 2)
    d2 = []
    for x, y, c in zip(stars["x_px"][clean], stars["y_px"][clean], stars["covariance_px2"][clean]):
        r = np.hypot(truth["x_px"] - x, truth["y_px"] - y)
        i = int(np.argmin(r))
        if r[i] < 1.5:
            e = np.array([x - truth["x_px"][i], y - truth["y_px"][i]])
            d2.append(float(e @ np.linalg.solve(c, e)))
    # Matched centroids: chi-squared with 2 degrees of freedom, mean 2 (the calibrated covariance).
    assert len(d2) > 20
    assert 1.0 < np.mean(d2) < 4.0, np.mean(d2)
    assert np.allclose(np.linalg.norm(stars["direction_sensor"][clean], axis=1), 1.0)


def test_solve_recovers_the_rendered_attitude():
    image, truth = sextant.render(120.0, 35.0, 20.0, seed=5)
    solution = sextant.solve(sextant.detect(image, model_toml=truth["model_toml"]))
    assert solution["valid"], solution
    err = _quat_angle_arcsec(solution["inertial_from_sensor_xyzw"], truth["inertial_from_sensor_xyzw"])
    assert err < 30.0, err
    ra, dec, roll = solution["ra_dec_roll_deg"]
    assert abs(ra - 120.0) < 0.01 and abs(dec - 35.0) < 0.01
    cov = solution["covariance_rad2"]
    assert cov.shape == (3, 3) and np.all(np.linalg.eigvalsh(cov) > 0)
    assert len(solution["matches"]) == len(solution["residuals_arcsec"]) >= 4
    ids = set(int(i) for i in truth["catalog_id"])
    assert all(hip in ids for _, hip in solution["matches"])


def test_a_solver_is_reused_and_an_empty_sky_says_why():
    solver = sextant.Solver(catalog="synthetic")
    image, truth = sextant.render(10.0, -40.0, 0.0, catalog="synthetic", seed=6)
    model = truth["model_toml"]
    assert solver.solve(sextant.detect(image, model_toml=model))["valid"]
    dark = np.full((1024, 1024), 57, dtype=np.uint16)
    none = solver.solve(sextant.detect(dark, model_toml=model))
    assert not none["valid"] and "too few to identify" in none["reason"]
    # Detections of an estimated camera have directions for a nominal field: refused, with the
    # way to solve such an image.
    with pytest.raises(ValueError, match="estimated from the frame.*sextant.solve\\(image"):
        solver.solve(sextant.detect(image))


def test_centroid_finds_a_window_star():
    # A 7x7 Gaussian star at (3.3, 2.8) on a flat background.
    yy, xx = np.mgrid[0:7, 0:7]
    window = 50.0 + 800.0 * np.exp(-((xx - 3.3) ** 2 + (yy - 2.8) ** 2) / (2 * 0.663**2))
    x, y = sextant.centroid(window, algorithm="gauss_fit")
    assert abs(x - 3.3) < 0.05 and abs(y - 2.8) < 0.05
    assert "gauss_fit" in sextant.algorithms() and "cog" in sextant.algorithms()


def test_errors_are_value_errors_with_the_librarys_words():
    with pytest.raises(ValueError, match="unknown"):
        sextant.detect(np.zeros((1024, 1024), dtype=np.uint16), algorithm="nope")
    with pytest.raises(ValueError, match="20x10 pixels, model_toml says 1024x1024"):
        sextant.detect(np.zeros((10, 20), dtype=np.uint16), model_toml=sextant.default_model_toml())
    with pytest.raises(ValueError, match="fov_deg = 0"):
        sextant.detect(np.zeros((64, 64), dtype=np.uint16), fov_deg=0.0)
    with pytest.raises(ValueError, match="bits = 17"):
        sextant.detect(np.zeros((64, 64), dtype=np.uint16), bits=17)
    with pytest.raises(ValueError, match="not finite|finite"):
        sextant.render(float("nan"), 0.0, 0.0)
    with pytest.raises(ValueError, match="model_toml"):
        sextant.render(0.0, 0.0, 0.0, model_toml="exposure_s = 'long'")
    with pytest.raises(ValueError, match="square"):
        sextant.centroid(np.zeros((5, 7)))
    with pytest.raises(ValueError):
        sextant.render(0.0, 0.0, 0.0, catalog="/nonexistent/catalog.csv")


def test_the_model_round_trips_through_toml():
    text = sextant.default_model_toml()
    assert "focal_length_mm" in text
    # A brighter sky background: every pixel ~43 DN higher.
    longer = text.replace("background_dn = 56.84", "background_dn = 100.0")
    assert longer != text
    a, _ = sextant.render(83.8, -1.2, 0.0, seed=7, model_toml=text)
    b, _ = sextant.render(83.8, -1.2, 0.0, seed=7)
    assert np.array_equal(a, b)
    c, _ = sextant.render(83.8, -1.2, 0.0, seed=7, model_toml=longer)
    assert 40.0 < c.astype(np.float64).mean() - a.astype(np.float64).mean() < 46.0


def test_calls_release_the_gil_so_threads_overlap():
    # Two threads render at once; with the GIL released both finish (no deadlock) with the
    # bytes a single thread gives.
    out = {}

    def work(k):
        out[k] = sextant.render(83.8, -1.2, 0.0, seed=8, frame_index=k)[0]

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert set(out) == {0, 1}
    assert np.array_equal(out[0], sextant.render(83.8, -1.2, 0.0, seed=8, frame_index=0)[0])


def _repo_root():
    from pathlib import Path

    return Path(__file__).resolve().parents[2]


def test_montecarlo_reproduces_the_golden_statistics():
    # tests/golden/montecarlo_small.csv: 400 runs, seed 77, magnitudes 0.5 2 4 6 7, every
    # algorithm (tests/integration/regress_montecarlo.rs writes it with the same configuration).
    r = sextant.montecarlo(runs=400, magnitudes=[0.5, 2.0, 4.0, 6.0, 7.0], seed=77, threads=2)
    golden = (_repo_root() / "tests/golden/montecarlo_small.csv").read_text().splitlines()[1:]
    assert len(golden) == len(r["algorithm"])
    for row, alg, mag, valid, rms, mag_err in zip(
        golden, r["algorithm"], r["magnitude"], r["valid"], r["centroid_err_rms_px"], r["mag_err_mean"]
    ):
        g = row.split(",")
        assert (g[0], float(g[1]), int(g[2])) == (alg, mag, valid)
        # The golden text carries 9 decimals (Rust's `{:.9}`): the same digits, correctly rounded.
        for text, value in ((g[3], rms), (g[4], mag_err)):
            assert (text == "NaN" and np.isnan(value)) or text == f"{value:.9f}", (row, value)
    # The thread count changes nothing.
    one = sextant.montecarlo(runs=400, magnitudes=[0.5, 2.0, 4.0, 6.0, 7.0], seed=77, threads=1)
    assert np.array_equal(one["centroid_err_rms_px"], r["centroid_err_rms_px"], equal_nan=True)
    with pytest.raises(ValueError, match="unknown algorithm"):
        sextant.montecarlo(runs=10, algorithms=["nope"])


def _write_bag_with_rosbags(directory, frames):
    """A bag no Sextant code wrote: rosbags' MCAP writer, standard types plus std_msgs/String."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    Image = store.types["sensor_msgs/msg/Image"]
    Imu = store.types["sensor_msgs/msg/Imu"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    Quaternion = store.types["geometry_msgs/msg/Quaternion"]
    Vector3 = store.types["geometry_msgs/msg/Vector3"]
    String = store.types["std_msgs/msg/String"]
    path = directory / "rosbags_bag"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        img_c = w.add_connection("/star_tracker/image", "sensor_msgs/msg/Image", typestore=store)
        imu_c = w.add_connection("/imu", "sensor_msgs/msg/Imu", typestore=store)
        str_c = w.add_connection("/note", "std_msgs/msg/String", typestore=store)
        for k, frame in enumerate(frames):
            hdr = Header(stamp=Time(sec=k, nanosec=0), frame_id="star_tracker")
            h, wd = frame.shape
            img = Image(header=hdr, height=h, width=wd, encoding="mono16", is_bigendian=0, step=2 * wd,
                        data=frame.astype("<u2").tobytes() and np.frombuffer(frame.astype("<u2").tobytes(), dtype=np.uint8))
            w.write(img_c, k * 1_000_000_000, store.serialize_cdr(img, "sensor_msgs/msg/Image"))
            zero9 = np.zeros(9)
            imu = Imu(header=hdr, orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0), orientation_covariance=zero9,
                      angular_velocity=Vector3(x=0.01 * k, y=0.0, z=-0.02), angular_velocity_covariance=zero9,
                      linear_acceleration=Vector3(x=0.0, y=0.0, z=0.0), linear_acceleration_covariance=zero9)
            w.write(imu_c, k * 1_000_000_000 + 1, store.serialize_cdr(imu, "sensor_msgs/msg/Imu"))
        w.write(str_c, 10, store.serialize_cdr(String(data="hello"), "std_msgs/msg/String"))
    return next(path.glob("*.mcap"))


def test_read_bag_streams_a_bag_rosbags_wrote_and_survives_truncation(tmp_path):
    frames = [sextant.render(83.8, -1.2, 0.0, seed=9, frame_index=k)[0] for k in range(3)]
    path = _write_bag_with_rosbags(tmp_path, frames)
    msgs = list(it := sextant.read_bag(str(path)))
    assert it.report["messages"] == 7 and not it.report["truncated"]
    images = [m for m in msgs if m["type"] == "sensor_msgs/msg/Image"]
    assert [m["message"]["header"]["stamp"]["sec"] for m in images] == [0, 1, 2]
    for m, frame in zip(images, frames):
        assert m["message"]["image"].dtype == np.uint16
        assert np.array_equal(m["message"]["image"], frame)
    imus = [m["message"] for m in msgs if m["type"] == "sensor_msgs/msg/Imu"]
    assert [i["angular_velocity"]["x"] for i in imus] == [0.0, 0.01, 0.02]
    note = [m for m in msgs if m["topic"] == "/note"][0]
    assert "raw" in note and b"hello" in note["raw"]
    # Cut in half: what is left is read, the report says so, nothing raises.
    cut = tmp_path / "cut.mcap"
    data = path.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    part = sextant.read_bag(str(cut))
    kept = list(part)
    assert part.report["truncated"] and len(kept) < 7
    assert all(np.array_equal(m["message"]["image"], frames[i]) for i, m in
               enumerate(m for m in kept if m["type"] == "sensor_msgs/msg/Image"))
    with pytest.raises(ValueError, match="not an MCAP"):
        sextant.read_bag(str(_repo_root() / "README.md"))
    with pytest.raises(ValueError):
        sextant.read_bag(str(tmp_path / "missing.mcap"))

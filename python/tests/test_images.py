"""Images of any camera from Python, against the CLI and an independent reference: a real
photograph (tests/data/real-sky/orion_belt.jpg, a copy of ../shared/real-sky/) solved with a
field hint and with none, checked against cedar-solve's answer in reference.csv; detection on a
1024x768 16-bit frame with the camera estimated from the frame; `calibrate` giving, byte for
byte, the camera file `sextant calibrate` writes; the database cache kept between calls.

    python -m pytest python/tests/test_images.py    (SEXTANT_BIN: the sextant binary, for the CLI comparison)
"""

import csv
import math
import os
import pathlib
import subprocess

import numpy as np
import pytest

import sextant

ROOT = pathlib.Path(__file__).resolve().parents[2]
REAL_SKY = ROOT / "tests" / "data" / "real-sky"
ORION = REAL_SKY / "orion_belt.jpg"


def _reference(name):
    with open(REAL_SKY / "reference.csv") as f:
        for row in csv.DictReader(f):
            if row["image"] == name:
                return {k: float(v) for k, v in row.items() if k != "image"}
    raise KeyError(name)


def _separation_deg(ra1, dec1, ra2, dec2):
    r = math.radians
    c = math.sin(r(dec1)) * math.sin(r(dec2)) + math.cos(r(dec1)) * math.cos(r(dec2)) * math.cos(r(ra1 - ra2))
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


@pytest.fixture(scope="module")
def database(tmp_path_factory):
    return tmp_path_factory.mktemp("databases")


def test_read_image_gives_the_clis_pixels_and_depth():
    image, info = sextant.read_image(ORION)
    assert image.dtype == np.uint16 and image.shape == (512, 512)
    assert info["bits"] == 8 and int(image.max()) <= 255
    with pytest.raises(ValueError, match="nonexistent"):
        sextant.read_image(REAL_SKY / "nonexistent.png")


@pytest.mark.parametrize("fov_deg", [10.0, None], ids=["fov_deg=10", "no hint"])
def test_a_real_photograph_is_solved_as_cedar_solve_solves_it(fov_deg, database):
    image, info = sextant.read_image(ORION)
    ref = _reference("orion_belt.jpg")
    s = sextant.solve(image, fov_deg=fov_deg, bits=info["bits"], database_dir=database)
    assert s["valid"], s
    # An estimated camera's boresight is the image centre (principal point at the centre).
    ra, dec, _ = s["ra_dec_roll_deg"]
    # cedar-solve's boresight and field (reference.csv), within the CLI real-sky test's bounds
    # (crates/sextant-cli/tests/real_sky.rs: 0.1°, 2 %).
    assert _separation_deg(ra, dec, ref["ra_deg"], ref["dec_deg"]) < 0.1, (ra, dec, ref)
    assert abs(s["horizontal_fov_deg"] / ref["fov_deg"] - 1.0) < 0.02, (s["horizontal_fov_deg"], ref)
    assert len(s["matches"]) >= 10
    lo, hi = s["searched_fov_deg"]
    assert (lo, hi) == ((pytest.approx(9.0), pytest.approx(11.0)) if fov_deg else (pytest.approx(5.0), 40.0))
    # The same answer from solve_image, and the databases are now kept in the directory.
    again = sextant.solve_image(image, fov_deg=fov_deg, bits=info["bits"], database_dir=database)
    assert again["inertial_from_sensor_xyzw"] == s["inertial_from_sensor_xyzw"]
    assert any(p.suffix == ".sxdb" for p in database.iterdir())


def test_the_default_database_cache_is_the_users_cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("SEXTANT_DATABASE_DIR", str(tmp_path / "mine"))
    assert sextant.database_dir() == str(tmp_path / "mine")
    image, info = sextant.read_image(ORION)
    assert sextant.solve(image, fov_deg=10.0, bits=info["bits"])["valid"]
    kept = list((tmp_path / "mine").iterdir())
    assert len(kept) == 1 and kept[0].suffix == ".sxdb", kept
    monkeypatch.delenv("SEXTANT_DATABASE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert sextant.database_dir() == str(tmp_path / "xdg" / "sextant" / "databases")
    monkeypatch.setenv("SEXTANT_DATABASE_DIR", "")
    assert sextant.database_dir() is None


def test_a_photograph_with_no_stars_says_why(database):
    image, info = sextant.read_image(REAL_SKY / "roof.jpg")
    s = sextant.solve(image, fov_deg=15.0, bits=info["bits"], database_dir=database)
    assert not s["valid"] and s["reason"].startswith("no attitude:"), s


def test_detection_on_a_1024x768_16_bit_frame_estimates_the_camera(database):
    text = sextant.default_model_toml().replace("height_px = 1024", "height_px = 768")
    assert "height_px = 768" in text
    image, truth = sextant.render(83.8, -1.2, 0.0, seed=9, model_toml=text)
    assert image.shape == (768, 1024)
    stars = sextant.detect(image)  # no camera: estimated from the frame
    assert stars["camera"] == "estimated" and stars["model_toml"] is None
    # The renderer's PSF is 0.663 px; the estimate comes from the frame's own stars.
    assert 0.45 < stars["psf_sigma_px"] < 0.85, stars["psf_sigma_px"]
    clean = stars["flags"] == 0
    found = 0
    for x, y in zip(stars["x_px"][clean], stars["y_px"][clean]):
        if np.min(np.hypot(truth["x_px"] - x, truth["y_px"] - y)) < 0.5:
            found += 1
    bright = int(np.sum(truth["magnitude"] < 5.5))
    # Every star to V 5.5 is bright on this frame: at least that many clean detections sit on a
    # true position.
    assert found >= bright > 5, (found, bright)
    # The same frame solved with no hint at all.
    s = sextant.solve(image, database_dir=database)
    assert s["valid"], s
    ra, dec, _ = s["ra_dec_roll_deg"]
    assert _separation_deg(ra, dec, 83.8, -1.2) < 0.02


def test_calibrate_writes_the_clis_camera_file(tmp_path, database):
    cli = os.environ.get("SEXTANT_BIN")
    if not cli:
        pytest.fail("SEXTANT_BIN is not set: the comparison needs the sextant binary (launch-scripts/test sets it)")
    out = tmp_path / "camera.toml"
    subprocess.run(
        [cli, "calibrate", str(ORION), "--out", str(out), "--database", str(database)],
        check=True,
        capture_output=True,
    )
    cal = sextant.calibrate([ORION], database_dir=database)
    assert cal["camera_toml"] == out.read_text()
    assert cal["frames"] == 1 and cal["rms_px"] <= cal["pinhole_rms_px"]
    # The fitted camera is one the library reads back: detect with it, and solve with it.
    image, info = sextant.read_image(ORION)
    stars = sextant.detect(image, model_toml=cal["camera_toml"], bits=info["bits"])
    assert stars["camera"] == "given"
    known = sextant.solve(image, model_toml=cal["camera_toml"], bits=info["bits"], database_dir=database)
    assert known["valid"], known
    with pytest.raises(ValueError, match="not both"):
        sextant.solve(image, model_toml=cal["camera_toml"], fov_deg=10.0)

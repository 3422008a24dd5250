#!/usr/bin/env python3
"""Independent reference for tests/integration/solar_system.rs: skyfield (Brandon Rhodes) on the
DE421 file that PyPI's skyfield-data ships, offline.

    pip install skyfield==1.55 skyfield-data==7.0.0
    python3 tests/integration/skyfield_reference.py '{"dates": [...], "tle": [l1, l2], ...}'

Input (JSON, argv[1]): "dates" (ISO UTC strings) for geocentric places, "tle" (two lines),
"sat_dates" (ISO UTC strings) for the satellite, "stars" ([ra_deg, dec_deg] pairs).
Output (JSON on stdout), SI units, ICRF/GCRS axes:
  de421_path, geocentric: [{tdb_jd, sun_m, moon_m, earth_velocity_m_s, planets}],
  (planets: for Mercury, Venus, Mars and the barycentres of Jupiter to Neptune, the astrometric
  position_m from the Earth's centre and skyfield's planetary_magnitude, Mallama & Hilton 2018)
  satellite: [{position_m, velocity_m_s, sun_m, moon_m, velocity_bary_m_s, stars: [[x,y,z]]}]
  ("stars" are apparent directions from the satellite: aberration and gravitational deflection).
"""
import json
import os
import sys
import warnings
from datetime import datetime, timezone

warnings.simplefilter("ignore")  # skyfield-data's "finals2000A.all has expired": UT1 is not used here

from skyfield.api import EarthSatellite, Loader, Star  # noqa: E402
from skyfield.magnitudelib import planetary_magnitude  # noqa: E402
from skyfield_data import get_skyfield_data_path  # noqa: E402

request = json.loads(sys.argv[1])
path = get_skyfield_data_path()
load = Loader(path)
ts = load.timescale(builtin=True)
eph = load("de421.bsp")
earth, sun, moon = eph["earth"], eph["sun"], eph["moon"]
PLANETS = ["mercury", "venus", "mars", "jupiter barycenter", "saturn barycenter", "uranus barycenter",
           "neptune barycenter"]


def at(iso):
    return ts.from_datetime(datetime.fromisoformat(iso).replace(tzinfo=timezone.utc))


out = {"de421_path": os.path.join(path, "de421.bsp"), "geocentric": [], "satellite": []}
for iso in request["dates"]:
    t = at(iso)
    e = earth.at(t)
    out["geocentric"].append({
        "tdb_jd": t.tdb,
        "sun_m": list(e.observe(sun).position.m),
        "moon_m": list(e.observe(moon).position.m),
        "earth_velocity_m_s": list(e.velocity.m_per_s),
        "planets": [
            {"position_m": list(a.position.m), "v_mag": float(planetary_magnitude(a))}
            for a in (e.observe(eph[name]) for name in PLANETS)
        ],
    })
sat = EarthSatellite(request["tle"][0], request["tle"][1], "reference", ts)
stars = [Star(ra_hours=ra / 15.0, dec_degrees=dec) for ra, dec in request["stars"]]
for iso in request["sat_dates"]:
    t = at(iso)
    g = sat.at(t)
    obs = (earth + sat).at(t)
    out["satellite"].append({
        "position_m": list(g.position.m),
        "velocity_m_s": list(g.velocity.m_per_s),
        "sun_m": list(obs.observe(sun).position.m),
        "moon_m": list(obs.observe(moon).position.m),
        "velocity_bary_m_s": list(obs.velocity.m_per_s),
        "stars": [list(obs.observe(s).apparent().position.m) for s in stars],
    })
print(json.dumps(out))

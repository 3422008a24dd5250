"""Sextant for Python: a star tracker's image chain on numpy arrays.

    import sextant
    image, truth = sextant.render(83.8, -1.2, 0.0, seed=1)   # uint16 frame and its truth
    stars = sextant.detect(image, model_toml=truth["model_toml"])  # dict of arrays, one per detection
    solution = sextant.solve(stars)                            # dict: valid, quaternion, covariance, ...

    photo, info = sextant.read_image("orion_belt.jpg")        # any camera's image (PNG, JPEG, TIFF, FITS)
    solution = sextant.solve(photo, fov_deg=10, bits=info["bits"])  # field hint, or none at all
    camera = sextant.calibrate(["orion_belt.jpg"])["camera_toml"]   # the camera file `sextant calibrate` writes

Conventions (pixels, frames, quaternions, units) are the project's (docs/conventions.md); the
reference is docs/python.md. Errors are ValueError with the library's own messages.
"""

from ._sextant import (  # noqa: F401
    BagMessages,
    Solver,
    __version__,
    algorithms,
    calibrate,
    database_dir,
    read_image,
    solve_image,
    campaign_merge,
    campaign_runs,
    campaign_shard,
    centroid,
    default_model_toml,
    detect,
    montecarlo,
    read_bag,
    render,
    solve,
)

__all__ = [
    "BagMessages",
    "Solver",
    "algorithms",
    "calibrate",
    "database_dir",
    "read_image",
    "solve_image",
    "campaign_merge",
    "campaign_runs",
    "campaign_shard",
    "centroid",
    "default_model_toml",
    "detect",
    "montecarlo",
    "read_bag",
    "render",
    "solve",
    "__version__",
]

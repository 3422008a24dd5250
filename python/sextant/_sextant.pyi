"""Typed stubs of the compiled module (python/src/lib.rs); docs/python.md is the reference."""

import os
from typing import Any, Iterator, Literal, Optional, TypedDict, Union

import numpy as np
import numpy.typing as npt

__version__: str

class Truth(TypedDict):
    catalog_id: npt.NDArray[np.uint32]
    x_px: npt.NDArray[np.float64]
    y_px: npt.NDArray[np.float64]
    magnitude: npt.NDArray[np.float64]
    flux_dn: npt.NDArray[np.float64]
    direction_sensor: npt.NDArray[np.float64]  # (n, 3)
    inertial_from_sensor_xyzw: list[float]
    model_toml: str  # the camera the frame was rendered with

class Detections(TypedDict):
    x_px: npt.NDArray[np.float64]
    y_px: npt.NDArray[np.float64]
    flux_dn: npt.NDArray[np.float64]
    magnitude: npt.NDArray[np.float64]
    snr: npt.NDArray[np.float64]
    covariance_px2: npt.NDArray[np.float64]  # (n, 2, 2)
    direction_sensor: npt.NDArray[np.float64]  # (n, 3)
    flags: npt.NDArray[np.uint32]
    peak_u: npt.NDArray[np.uint32]
    peak_v: npt.NDArray[np.uint32]
    peak_dn: npt.NDArray[np.uint16]
    pixel_count: npt.NDArray[np.uint32]
    algorithm: str
    camera: Literal["given", "estimated"]
    psf_sigma_px: float
    model_toml: Optional[str]

class Solution(TypedDict, total=False):
    valid: bool
    inertial_from_sensor_xyzw: list[float]
    ra_dec_roll_deg: list[float]
    covariance_rad2: npt.NDArray[np.float64]  # (3, 3)
    matches: list[tuple[int, int]]
    residuals_arcsec: npt.NDArray[np.float64]
    false_probability: float
    reason: str

def default_model_toml() -> str: ...
def algorithms() -> list[str]: ...
def render(
    ra_deg: Optional[float] = None,
    dec_deg: Optional[float] = None,
    roll_deg: Optional[float] = None,
    *,
    inertial_from_sensor_xyzw: Optional[tuple[float, float, float, float]] = None,
    seed: int = 1,
    frame_index: int = 0,
    catalog: str = "hipparcos",
    rate_sensor_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0),
    model_toml: Optional[str] = None,
    mag_limit: float = 7.5,
) -> tuple[npt.NDArray[np.uint16], Truth]: ...
def detect(
    image: npt.NDArray[np.uint16],
    *,
    algorithm: str = "gauss_fit",
    model_toml: Optional[str] = None,
    fov_deg: Optional[float] = None,
    bits: int = 16,
) -> Detections: ...
def centroid(
    window: npt.NDArray[np.float64], *, algorithm: str = "gauss_fit", model_toml: Optional[str] = None
) -> tuple[float, float]: ...
PathLike = Union[str, "os.PathLike[str]"]

class ImageSolution(TypedDict, total=False):
    valid: bool
    stars_used: int
    detections: int
    searched_fov_deg: list[float]  # [min, max], horizontal
    psf_sigma_px: float
    solve_s: float
    x_px: npt.NDArray[np.float64]  # the positions the search used
    y_px: npt.NDArray[np.float64]
    inertial_from_sensor_xyzw: list[float]
    ra_dec_roll_deg: list[float]
    covariance_rad2: npt.NDArray[np.float64]  # (3, 3)
    horizontal_fov_deg: float
    focal_length_px: float
    matches: list[tuple[int, int]]  # (index into x_px/y_px, catalog id)
    residuals_arcsec: npt.NDArray[np.float64]
    false_probability: float
    reason: str

class Calibration(TypedDict):
    camera_toml: str
    model: str
    rms_px: float
    pinhole_rms_px: float
    fitted: list[tuple[str, float, float]]
    frames: int
    images: list[Optional[tuple[int, float, float]]]

def solve(
    stars_or_image: Union[Detections, npt.NDArray[np.uint16]],
    *,
    catalog: str = "hipparcos",
    model_toml: Optional[str] = None,
    fov_deg: Optional[float] = None,
    algorithm: str = "gauss_fit",
    database_dir: Optional[PathLike] = None,
    bits: int = 16,
) -> Union[Solution, ImageSolution]: ...
def read_image(path: PathLike) -> tuple[npt.NDArray[np.uint16], dict[str, Any]]: ...
def solve_image(
    image: npt.NDArray[np.uint16],
    *,
    fov_deg: Optional[float] = None,
    model_toml: Optional[str] = None,
    catalog: str = "hipparcos",
    algorithm: str = "gauss_fit",
    database_dir: Optional[PathLike] = None,
    bits: int = 16,
) -> ImageSolution: ...
def calibrate(
    images: list[Union[PathLike, npt.NDArray[np.uint16]]],
    *,
    fov_deg: Optional[float] = None,
    catalog: str = "hipparcos",
    algorithm: str = "gauss_fit",
    database_dir: Optional[PathLike] = None,
    bits: int = 16,
) -> Calibration: ...
def database_dir() -> Optional[str]: ...

class Solver:
    def __init__(self, *, catalog: str = "hipparcos", model_toml: Optional[str] = None) -> None: ...
    def solve(self, stars: Detections) -> Solution: ...

def montecarlo(
    *,
    runs: Optional[int] = None,
    magnitudes: Optional[list[float]] = None,
    algorithms: Optional[list[str]] = None,
    seed: Optional[int] = None,
    config_toml: Optional[str] = None,
    threads: int = 0,
) -> dict[str, Any]: ...

class BagMessages(Iterator[dict[str, Any]]):
    def __iter__(self) -> "BagMessages": ...
    def __next__(self) -> dict[str, Any]: ...
    @property
    def report(self) -> Optional[dict[str, Any]]: ...

def read_bag(path: str) -> BagMessages: ...

def campaign_runs(config_path: Union[str, "os.PathLike[str]"]) -> int: ...
def campaign_shard(
    config_path: Union[str, "os.PathLike[str]"],
    out_dir: Union[str, "os.PathLike[str]"],
    shard: int,
    shards: int,
    *,
    threads: int = 1,
) -> Literal["written", "complete"]: ...
def campaign_merge(out_dir: Union[str, "os.PathLike[str]"]) -> dict[str, Any]: ...

"""Type stubs of the pivotcal package (the functions' documentation is in __init__.py)."""

import os
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

PathLike = Union[str, "os.PathLike[str]"]
Poses = Union[npt.ArrayLike, Tuple[npt.ArrayLike, npt.ArrayLike]]
Columns = Union[None, str, Sequence[str]]

__version__: str
FORMATS: List[str]
METHODS: List[str]
ROBUST: List[str]

class DegenerateError(ValueError):
    """The poses cannot give a calibration; ``reason`` says why."""

    reason: str

class FormatError(ValueError):
    """A recording cannot be read; ``file`` and ``line`` say where."""

    file: str
    line: Optional[int]

class Calibration:
    """The result of :func:`calibrate`, as ``pivotcal calibrate`` reports it."""

    @property
    def tip(self) -> npt.NDArray[np.float64]: ...
    @property
    def pivot(self) -> npt.NDArray[np.float64]: ...
    @property
    def tip_covariance(self) -> npt.NDArray[np.float64]: ...
    @property
    def pivot_covariance(self) -> npt.NDArray[np.float64]: ...
    @property
    def rms_component(self) -> float: ...
    @property
    def rms_distance(self) -> float: ...
    @property
    def mean_distance(self) -> float: ...
    @property
    def max_distance(self) -> float: ...
    @property
    def poses_total(self) -> int: ...
    @property
    def poses_used(self) -> int: ...
    @property
    def outliers(self) -> npt.NDArray[np.int64]: ...
    @property
    def poses_rejected(self) -> int: ...
    @property
    def poses_trimmed(self) -> int: ...
    @property
    def warnings(self) -> List[str]: ...
    @property
    def method(self) -> str: ...
    @property
    def robust(self) -> str: ...
    @property
    def units(self) -> Optional[str]: ...
    @property
    def frame(self) -> str: ...
    @property
    def tip_to_tool(self) -> npt.NDArray[np.float64]: ...
    @property
    def tip_transform(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def tip_ellipsoid_semi_axes(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def tip_ellipsoid_axes(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def residual_variance(self) -> Optional[float]: ...
    @property
    def orientation_spread_deg(self) -> Optional[float]: ...
    @property
    def pivots(self) -> Optional[npt.NDArray[np.float64]]: ...
    @property
    def segments(self) -> Optional[List[Tuple[int, int, int]]]: ...
    @property
    def pivot_distances(self) -> Optional[List[Tuple[int, int, float]]]: ...
    @property
    def uncertainty(self) -> Optional[Dict[str, Any]]: ...
    def to_json(self) -> str: ...
    def to_dict(self) -> Dict[str, Any]: ...
    def report(self, path: PathLike) -> None:
        """Writes the report page ``pivotcal calibrate --report`` writes to ``path``."""
        ...

def calibrate(
    poses: Union[Poses, PathLike],
    *,
    method: str = ...,
    robust: str = ...,
    reference: Union[None, str, Poses] = ...,
    trim: bool = ...,
    multi_pivot: bool = ...,
    keep_duplicates: bool = ...,
    threshold: Optional[float] = ...,
    seed: int = ...,
    trans_noise: Optional[float] = ...,
    rot_noise_deg: Optional[float] = ...,
    spin: Union[None, Poses, PathLike] = ...,
    tool: Optional[str] = ...,
    format: Optional[str] = ...,
    columns: Columns = ...,
    tracker_accuracy: Optional[float] = ...,
    tracker_kind: str = ...,
) -> Calibration: ...
def pivot_calibration(
    tracking_matrices: npt.ArrayLike, configuration: Optional[Dict[str, Any]] = ...
) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], np.float64]: ...
def read(
    path: PathLike,
    *,
    tool: Optional[str] = ...,
    reference: Optional[str] = ...,
    format: Optional[str] = ...,
    columns: Columns = ...,
) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def digitize(
    calibration: Union[Calibration, npt.ArrayLike, PathLike],
    poses: Union[Poses, PathLike],
    *,
    reference: Union[None, str, Poses] = ...,
    tool: Optional[str] = ...,
    format: Optional[str] = ...,
    columns: Columns = ...,
) -> npt.NDArray[np.float64]: ...
def simulate(
    poses: int = ...,
    *,
    cone: float = ...,
    spin: float = ...,
    noise: float = ...,
    rot_noise: float = ...,
    outliers: float = ...,
    tip: Optional[Sequence[float]] = ...,
    pivot: Optional[Sequence[float]] = ...,
    seed: int = ...,
    reference_motion: Optional[Tuple[float, float]] = ...,
) -> Tuple[npt.NDArray[np.float64], Dict[str, Any]]: ...
def plan(
    noise: float,
    length: float,
    *,
    rot_noise: float = ...,
    cone: Optional[float] = ...,
    spin: float = ...,
    target_ci: Optional[float] = ...,
    poses: Optional[int] = ...,
    tracker_accuracy: Optional[float] = ...,
    tracker_kind: str = ...,
) -> Dict[str, Any]: ...

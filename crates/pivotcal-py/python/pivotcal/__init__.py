"""pivotcal: tool-tip (pivot) calibration for tracked tools.

A pose maps tool coordinates to tracker coordinates, ``p_tracker = R @ p_tool + t``
(PLUS's StylusToTracker, scikit-surgerycalibration's tracking matrix), given as an
``(N, 4, 4)`` array of homogeneous matrices or a tuple ``(R (N, 3, 3), t (N, 3))``.
Calibration solves ``R_i @ tip + t_i = pivot`` by least squares: ``tip`` in the tool
frame, ``pivot`` in the tracker frame (or a tracked reference's).

:func:`calibrate` is the calibration of the ``pivotcal`` command (the same library
function; :meth:`Calibration.to_json` is the document ``pivotcal calibrate --json``
prints, and :meth:`Calibration.report` writes the page ``pivotcal calibrate --report``
writes). :func:`pivot_calibration` is a drop-in for scikit-surgerycalibration's::

    from pivotcal import pivot_calibration
    # was: from sksurgerycalibration.algorithms.pivot import pivot_calibration

Errors derive from ``ValueError``: :class:`DegenerateError` when the poses cannot give
a calibration (``reason`` says why), :class:`FormatError` when a file cannot be read
(``file`` and ``line`` say where).
"""

import os
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _pivotcal
from ._pivotcal import (
    FORMATS,
    METHODS,
    ROBUST,
    Calibration,
    DegenerateError,
    FormatError,
    __version__,
)

__all__ = [
    "Calibration",
    "DegenerateError",
    "FormatError",
    "FORMATS",
    "METHODS",
    "ROBUST",
    "calibrate",
    "digitize",
    "pivot_calibration",
    "plan",
    "read",
    "simulate",
    "__version__",
]

PathLike = Union[str, "os.PathLike[str]"]
Poses = Union[np.ndarray, Tuple[Any, Any], Sequence[Any]]


def _is_path(x: Any) -> bool:
    return isinstance(x, (str, os.PathLike))


def _matrices(poses: Any, what: str = "poses") -> np.ndarray:
    """An ``(N, 4, 4)`` C-contiguous float64 array from what the user gave: an array-like
    of 4x4 (or 3x4) matrices, a single 4x4, or a tuple ``(R, t)``."""
    if isinstance(poses, tuple) and len(poses) == 2 and not _looks_like_matrices(poses):
        r = np.asarray(poses[0], dtype=np.float64)
        t = np.asarray(poses[1], dtype=np.float64)
        if r.shape == (3, 3):
            r = r[None]
        if t.shape in ((3,), (3, 1)):
            t = t.reshape(1, 3)
        if t.ndim == 3 and t.shape[1:] == (3, 1):
            t = t[:, :, 0]
        if r.ndim != 3 or r.shape[1:] != (3, 3):
            raise ValueError(f"{what}: R must have shape (N, 3, 3), not {r.shape}")
        if t.shape != (r.shape[0], 3):
            raise ValueError(
                f"{what}: t must have shape ({r.shape[0]}, 3) to match R {r.shape}, not {t.shape}"
            )
        m = np.zeros((r.shape[0], 4, 4))
        m[:, :3, :3] = r
        m[:, :3, 3] = t
        m[:, 3, 3] = 1.0
        return m
    try:
        a = np.asarray(poses, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{what} must be an (N, 4, 4) array of poses: {e}") from None
    if a.shape == (4, 4):
        a = a[None]
    if a.ndim == 3 and a.shape[1:] == (3, 4):
        bottom = np.zeros((a.shape[0], 1, 4))
        bottom[:, 0, 3] = 1.0
        a = np.concatenate([a, bottom], axis=1)
    if a.ndim != 3 or a.shape[1:] != (4, 4):
        raise ValueError(f"{what} must have shape (N, 4, 4) (or be (R, t)), not {a.shape}")
    return np.ascontiguousarray(a)


def _looks_like_matrices(t: tuple) -> bool:
    """Whether a 2-tuple is two 4x4 poses rather than (R, t)."""
    return all(np.shape(x) == (4, 4) for x in t)


def _source(poses: Any, what: str = "poses") -> Union[str, np.ndarray]:
    return os.fspath(poses) if _is_path(poses) else _matrices(poses, what)


def _columns(columns: Union[None, str, Sequence[str]]) -> Optional[List[str]]:
    if columns is None:
        return None
    if isinstance(columns, str):
        columns = columns.split(",")
    return [str(c).strip() for c in columns]


def calibrate(
    poses: Union[Poses, PathLike],
    *,
    method: str = "one-step",
    robust: str = "auto",
    reference: Union[None, str, Poses] = None,
    trim: bool = False,
    multi_pivot: bool = False,
    keep_duplicates: bool = False,
    threshold: Optional[float] = None,
    seed: int = 0,
    trans_noise: Optional[float] = None,
    rot_noise_deg: Optional[float] = None,
    spin: Union[None, Poses, PathLike] = None,
    tool: Optional[str] = None,
    format: Optional[str] = None,
    columns: Union[None, str, Sequence[str]] = None,
    tracker_accuracy: Optional[float] = None,
    tracker_kind: str = "optical",
) -> Calibration:
    """Calibrates the tip, as ``pivotcal calibrate`` does.

    :param poses: an ``(N, 4, 4)`` array of StylusToTracker matrices, a tuple
        ``(R (N, 3, 3), t (N, 3))``, or the path of a recording in any format the
        command reads (see ``FORMATS``).
    :param method: the estimator, one of ``METHODS`` (``"one-step"``, least squares,
        by default).
    :param robust: the outlier handling, one of ``ROBUST`` (``"auto"`` by default:
        clean data, every pose; slips found, RANSAC).
    :param reference: a moving reference: for arrays, its ``(N, 4, 4)``
        ReferenceToTracker poses, one per tool pose; for a file, the reference tool's
        name. The pivot is then in the reference's frame.
    :param trim: cut the motion before and after the pivoting.
    :param multi_pivot: the tip visits several divots (``pivots``, ``segments``).
    :param keep_duplicates: keep exact consecutive repeats of a pose.
    :param threshold: tip-to-pivot distance beyond which a pose is an outlier, for
        robust="auto", "ransac" and "irls" (refused with the others).
    :param seed: seed of the robust methods' random pose sets.
    :param trans_noise: with ``rot_noise_deg``, the tracker noise for the weighted and
        corrected methods (estimated when not given).
    :param rot_noise_deg: rotation noise, degrees.
    :param spin: a second recording spinning the tool about its shaft (array or path).
    :param tool: which tool of a file holding several.
    :param format: force a file format (one of ``FORMATS``).
    :param columns: column names of a headerless table (``"x,y,z,qx,qy,qz,qw"``).
    :param tracker_accuracy: the tracker's stated RMS accuracy (input units, e.g. 0.25
        for an optical tracker in mm): its systematic error, which no single recording
        shows, is added to the covariances; without it they cover the recording's noise
        only (``Calibration.uncertainty["covers"]`` says which).
    :param tracker_kind: ``"optical"`` (markers fitted per frame, the default) or
        ``"electromagnetic"`` (``"em"``: a sensor reporting its own pose), which sets how
        fast the accuracy's error changes across the volume.
    :returns: a :class:`Calibration`; ``cal.report("page.html")`` writes its report
        page (one self-contained HTML file: the summary, the figures, the warnings).
    :raises DegenerateError: the poses cannot give a calibration.
    :raises FormatError: a file cannot be read.
    :raises ValueError: a bad argument, a wrong shape, a NaN or a matrix that is no rigid
        transform (the message names the pose).
    """
    src = _source(poses)
    if reference is not None and not isinstance(reference, str):
        if not isinstance(src, np.ndarray):
            raise ValueError("with poses from a file, reference is the reference tool's name")
        reference = _matrices(reference, "reference")
    spin_src = None if spin is None else _source(spin, "spin")
    return _pivotcal.calibrate(
        src,
        method=method,
        robust=robust,
        reference=reference,
        trim=bool(trim),
        multi_pivot=bool(multi_pivot),
        keep_duplicates=bool(keep_duplicates),
        threshold=None if threshold is None else float(threshold),
        seed=int(seed),
        trans_noise=None if trans_noise is None else float(trans_noise),
        rot_noise_deg=None if rot_noise_deg is None else float(rot_noise_deg),
        spin=spin_src,
        tool=tool,
        format=format,
        columns=_columns(columns),
        tracker_accuracy=None if tracker_accuracy is None else float(tracker_accuracy),
        tracker_kind=str(tracker_kind),
    )


def pivot_calibration(
    tracking_matrices: np.ndarray, configuration: Optional[Dict[str, Any]] = None
) -> Tuple[np.ndarray, np.ndarray, float]:
    """scikit-surgerycalibration's ``pivot_calibration``, computed by pivotcal.

    The algebraic one-step least squares over every pose (no outlier rejection, repeats
    kept), as ``sksurgerycalibration.algorithms.pivot.pivot_calibration`` computes it.

    It is the deliberate fast path: one step and no robust step, straight over the
    array, without the engine's accounting of skipped, repeated and rejected poses, its
    uncertainty or its warnings. It gives the tip and pivot of the engine's one-step
    calibration of the same poses, ``calibrate(poses, method="one-step", robust="none",
    keep_duplicates=True)``, which also reports how certain they are; use ``calibrate``
    where the recording may hold slips.

    :param tracking_matrices: ``(N, 4, 4)`` tracking matrices (tool to tracker).
    :param configuration: None, or ``{"method": "aos"}``.
    :returns: ``(pointer_offset, pivot_location, residual_error)``: the tip in the tool
        frame, shape (3, 1); the pivot in the tracker frame, shape (3, 1); and the RMS
        of the residual components, ``sqrt(sum |R_i tip + t_i - pivot|^2 / 3N)``
        (pivotcal's ``rms_component``).
    :raises DegenerateError: (a ``ValueError``) the poses cannot give a calibration.
    :raises ValueError: a wrong shape, a NaN or a matrix that is no rigid transform.
    """
    if configuration is not None:
        method = configuration.get("method", "aos")
        if method != "aos":
            raise ValueError(
                f"method {method!r}: pivotcal.pivot_calibration computes the algebraic one-step "
                "method ('aos'); for outliers use pivotcal.calibrate(poses, robust='ransac'), "
                "for a sphere fit pivotcal.calibrate(poses, method='sphere')"
            )
    m = _matrices(tracking_matrices, "tracking_matrices")
    tip, pivot, rms = _pivotcal.pivot_calibration(m)
    return (
        np.array(tip, dtype=np.float64).reshape(3, 1),
        np.array(pivot, dtype=np.float64).reshape(3, 1),
        np.float64(rms),
    )


def read(
    path: PathLike,
    *,
    tool: Optional[str] = None,
    reference: Optional[str] = None,
    format: Optional[str] = None,
    columns: Union[None, str, Sequence[str]] = None,
) -> Tuple[np.ndarray, np.ndarray]:
    """Reads a recording, in any format the command reads.

    :returns: ``(poses, times)``: the valid poses as an ``(N, 4, 4)`` float64 array
        (records with a bad status or a missing tool are left out) and their times,
        shape (N,), NaN where the file has none. With ``reference``, the poses are
        ``inverse(ReferenceToTracker) @ StylusToTracker`` of the same frame.
    :raises FormatError: the file cannot be read (``file`` and ``line`` say where).
    """
    return _pivotcal.read(
        os.fspath(path), tool=tool, reference=reference, format=format, columns=_columns(columns)
    )


def digitize(
    calibration: Union[Calibration, Sequence[float], np.ndarray, PathLike],
    poses: Union[Poses, PathLike],
    *,
    reference: Union[None, str, Poses] = None,
    tool: Optional[str] = None,
    format: Optional[str] = None,
    columns: Union[None, str, Sequence[str]] = None,
) -> np.ndarray:
    """Tip positions ``R_i @ tip + t_i``: the calibrated tool as a measuring device.

    :param calibration: a :class:`Calibration`, a tip (3,), or the path of a calibration
        JSON file written by ``pivotcal calibrate --out cal.json``.
    :param poses: as for :func:`calibrate` (array, ``(R, t)`` or a path).
    :param reference: reference poses (arrays) or the reference tool's name (files):
        the points are then in the reference's frame.
    :returns: ``(N, 3)`` positions, in the tracker frame (or the reference's); a row of
        NaN for a record of a file holding no usable pose.
    """
    if isinstance(calibration, Calibration):
        tip = calibration.tip
    elif _is_path(calibration):
        import json

        with open(os.fspath(calibration), encoding="utf-8") as f:
            try:
                tip = json.load(f)["tip"]
            except (ValueError, KeyError, TypeError) as e:
                raise ValueError(f"{os.fspath(calibration)}: not a pivotcal calibration file: {e}") from None
    else:
        tip = calibration
    tip = np.asarray(tip, dtype=np.float64).reshape(-1)
    if tip.shape != (3,):
        raise ValueError(f"the tip must have 3 coordinates, not {tip.shape}")
    src = _source(poses)
    if reference is not None and not isinstance(reference, str):
        if not isinstance(src, np.ndarray):
            raise ValueError("with poses from a file, reference is the reference tool's name")
        reference = _matrices(reference, "reference")
    return _pivotcal.digitize(
        [float(x) for x in tip],
        src,
        reference=reference,
        tool=tool,
        format=format,
        columns=_columns(columns),
    )


def simulate(
    poses: int = 500,
    *,
    cone: float = 30.0,
    spin: float = 180.0,
    noise: float = 0.2,
    rot_noise: float = 0.02,
    outliers: float = 0.0,
    tip: Optional[Sequence[float]] = None,
    pivot: Optional[Sequence[float]] = None,
    seed: int = 1,
    reference_motion: Optional[Tuple[float, float]] = None,
) -> Tuple[np.ndarray, Dict[str, Any]]:
    """A simulated pivoting recording with a known answer, as ``pivotcal simulate``.

    The shaft tilts uniformly over a cone of half-angle ``cone`` (degrees) and spins by
    up to ``spin`` degrees each side; Gaussian noise ``noise`` (per coordinate) and
    ``rot_noise`` (degrees per axis); a fraction ``outliers`` of poses slips out of the
    divot by 2-20 units.

    :param reference_motion: ``(mm, deg)``: put the divot on a tracked reference that
        drifts this far over the recording; the truth's pivot is then in its frame.
    :returns: ``(poses, truth)``: StylusToTracker poses ``(N, 4, 4)``, and a dict with
        ``tip`` (3,), ``pivot`` (3,), ``frame`` (``"Tracker"`` or ``"Reference"``),
        ``slipped`` (indices of the slipped poses) and ``reference`` (the reference's
        ``(N, 4, 4)`` poses, or None).
    """
    if int(poses) < 0:
        raise ValueError("poses must be a non-negative number")
    motion = None if reference_motion is None else (float(reference_motion[0]), float(reference_motion[1]))
    m, t, p, slipped, ref = _pivotcal.simulate(
        int(poses),
        cone=float(cone),
        spin=float(spin),
        noise=float(noise),
        rot_noise=float(rot_noise),
        outliers=float(outliers),
        tip=None if tip is None else [float(x) for x in tip],
        pivot=None if pivot is None else [float(x) for x in pivot],
        seed=int(seed),
        reference_motion=motion,
    )
    truth = {
        "tip": t,
        "pivot": p,
        "frame": "Tracker" if ref is None else "Reference",
        "slipped": np.flatnonzero(slipped),
        "reference": ref,
    }
    return m, truth


def plan(
    noise: float,
    length: float,
    *,
    rot_noise: float = 0.0,
    cone: Optional[float] = None,
    spin: float = 180.0,
    target_ci: Optional[float] = None,
    poses: Optional[int] = None,
    tracker_accuracy: Optional[float] = None,
    tracker_kind: str = "optical",
) -> Dict[str, Any]:
    """Before recording: from the Cramér-Rao bound, how many poses (``cone`` and
    ``target_ci``), what 95% tip radius (``cone`` and ``poses``) or what cone
    (``poses`` and ``target_ci``), as ``pivotcal plan --json``.

    :param noise: tracker translation noise, standard deviation per coordinate.
    :param length: distance from the tool's origin (its markers) to the tip.
    :param rot_noise: rotation noise, degrees.
    :param tracker_accuracy: the tracker's stated RMS accuracy: its systematic error
        adds a part no number of poses shrinks (``accuracy_ci95``); a target below it
        raises DegenerateError.
    :param tracker_kind: ``"optical"`` or ``"electromagnetic"`` (``"em"``), as for
        :func:`calibrate`.
    :returns: the dict of ``pivotcal plan --json``: ``answer``, ``poses``, ``cone_deg``,
        ``tip_ci95`` (the 95% tip radius), ``tip_rms_bound``, ...
    :raises DegenerateError: the target cannot be reached, or the motion cannot
        determine the tip.
    """
    return _pivotcal.plan(
        float(noise),
        float(length),
        rot_noise=float(rot_noise),
        cone=None if cone is None else float(cone),
        spin=float(spin),
        target_ci=None if target_ci is None else float(target_ci),
        poses=None if poses is None else int(poses),
        tracker_accuracy=None if tracker_accuracy is None else float(tracker_accuracy),
        tracker_kind=str(tracker_kind),
    )

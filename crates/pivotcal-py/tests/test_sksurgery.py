"""pivotcal.pivot_calibration against scikit-surgerycalibration itself, on the same arrays."""
import os

import numpy as np
import pytest

import pivotcal
from conftest import rodrigues

if os.environ.get("CI") == "true":
    # On CI the peer is installed (.ci/setup-python.sh): missing, it is a failure.
    import sksurgerycalibration.algorithms.pivot as sk
else:
    sk = pytest.importorskip(
        "sksurgerycalibration.algorithms.pivot",
        reason="scikit-surgerycalibration is not installed (run .ci/setup-python.sh)",
    )

HERE = os.path.dirname(os.path.abspath(__file__))
LSQR = os.path.join(HERE, "..", "..", "pivotcal", "tests", "data", "real", "lsqrrecipes")


def same(ours, theirs):
    (t1, p1, e1), (t2, p2, e2) = ours, theirs
    assert t1.shape == t2.shape == (3, 1) and p1.shape == p2.shape == (3, 1)
    assert t1.dtype == t2.dtype == np.float64 and p1.dtype == p2.dtype == np.float64
    assert isinstance(e1, type(e2)) and isinstance(e1, float)
    scale = max(1.0, float(np.abs(p2).max()))
    np.testing.assert_allclose(t1, t2, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(p1, p2, rtol=0, atol=1e-9 * scale)
    assert abs(e1 - e2) <= 1e-9 * max(1.0, e2)


@pytest.mark.parametrize(
    "kw",
    [
        dict(),
        dict(noise=0.5, rot_noise=0.1, cone=15),
        dict(outliers=0.1, seed=4),  # slips: both keep every pose
        dict(poses=7, cone=40, seed=9),
        dict(tip=[0.0, 0.0, -150.0], pivot=[-50.0, 300.0, -2000.0], seed=2),
    ],
)
def test_same_answer_as_sksurgery_on_simulated_arrays(kw):
    poses, _ = pivotcal.simulate(**kw) if "poses" in kw else pivotcal.simulate(300, **kw)
    same(pivotcal.pivot_calibration(poses), sk.pivot_calibration(poses))
    same(pivotcal.pivot_calibration(poses, {"method": "aos"}), sk.pivot_calibration(poses, {"method": "aos"}))


def test_same_answer_on_a_real_recording():
    # LSQRRecipes' NDI Vicra recording (x y z qx qy qz qs per row).
    path = os.path.join(LSQR, "pivotCalibrationData.txt")
    poses, _ = pivotcal.read(path, columns="x,y,z,qx,qy,qz,qw")
    assert poses.shape == (481, 4, 4)
    same(pivotcal.pivot_calibration(poses), sk.pivot_calibration(poses))


def test_residual_error_is_rms_component_of_calibrate():
    poses, _ = pivotcal.simulate(200, noise=0.3, seed=3)
    tip, pivot, e = pivotcal.pivot_calibration(poses)
    cal = pivotcal.calibrate(poses, robust="none", keep_duplicates=True)
    # From the streaming sums in one pass (calibrate sums the residuals in a second):
    # the same figure to 1e-9 relative.
    assert abs(e - cal.rms_component) < 1e-9 * cal.rms_component
    np.testing.assert_allclose(tip[:, 0], cal.tip, rtol=0, atol=1e-9)
    np.testing.assert_allclose(pivot[:, 0], cal.pivot, rtol=0, atol=1e-9)
    # The definition, computed here: sqrt(mean of the squared residual components).
    r = poses[:, :3, :3] @ cal.tip + poses[:, :3, 3] - cal.pivot
    assert abs(e - np.sqrt(np.mean(r * r))) < 1e-9


@pytest.mark.parametrize("noise", [1e-6, 1e-3, 0.05, 0.3, 3.0])
def test_residual_error_is_its_definition_at_every_noise(noise):
    # Small residuals next to the motion cancel digits in the sums' figure; there the
    # residuals are summed in a second pass. Either way the figure is its definition.
    poses, _ = pivotcal.simulate(2000, noise=noise, rot_noise=0.0, seed=11)
    tip, pivot, e = pivotcal.pivot_calibration(poses)
    r = poses[:, :3, :3] @ tip[:, 0] + poses[:, :3, 3] - pivot[:, 0]
    want = np.sqrt(np.mean(r * r))
    assert abs(e - want) <= 1e-9 * want


def test_repeated_poses_are_kept_as_sksurgery_keeps_them():
    poses, _ = pivotcal.simulate(50, noise=0.4, seed=6)
    rep = np.concatenate([poses, poses[:10], poses[:10]])
    same(pivotcal.pivot_calibration(rep), sk.pivot_calibration(rep))


def test_both_refuse_one_orientation_with_a_value_error():
    r = rodrigues([1, 0, 0], 20)
    poses = np.tile(np.eye(4), (20, 1, 1))
    poses[:, :3, :3] = r
    poses[:, :3, 3] = np.random.default_rng(0).normal(size=(20, 3))
    with pytest.raises(ValueError):
        sk.pivot_calibration(poses)
    with pytest.raises(pivotcal.DegenerateError) as e:
        pivotcal.pivot_calibration(poses)
    assert "same orientation" in e.value.reason


def test_other_sksurgery_methods_are_refused_with_advice():
    poses, _ = pivotcal.simulate(50)
    with pytest.raises(ValueError, match="robust='ransac'"):
        pivotcal.pivot_calibration(poses, {"method": "ransac"})

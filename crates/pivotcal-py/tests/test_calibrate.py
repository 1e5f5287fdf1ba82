"""pivotcal.calibrate and friends: known truths from simulations, and the command's own
output for the same input."""
import json
import os
import sys
import threading
import time

import numpy as np
import pytest

import pivotcal


def test_tip_and_pivot_within_their_ellipsoid_of_the_truth():
    poses, truth = pivotcal.simulate(500, noise=0.2, rot_noise=0.02, seed=11)
    cal = pivotcal.calibrate(poses)
    assert cal.tip.shape == (3,) and cal.pivot.shape == (3,)
    assert cal.tip_covariance.shape == (3, 3) and cal.pivot_covariance.shape == (3, 3)
    d = cal.tip - truth["tip"]
    # Mahalanobis distance under the reported covariance: chi2_3 99.9% is 16.3.
    assert d @ np.linalg.solve(cal.tip_covariance, d) < 16.3
    assert np.linalg.norm(cal.pivot - truth["pivot"]) < 0.5
    assert cal.poses_used == cal.poses_total == 500
    assert cal.outliers.shape == (0,)
    assert abs(cal.rms_distance - np.sqrt(3) * cal.rms_component) < 1e-12
    assert cal.mean_distance <= cal.rms_distance <= cal.max_distance
    assert cal.frame == "Tracker" and cal.method == "one-step" and cal.robust == "auto"
    np.testing.assert_array_equal(cal.tip_to_tool[:3, 3], cal.tip)
    assert cal.tip_ellipsoid_semi_axes.shape == (3,)
    assert "Calibration(tip=" in repr(cal)


def test_rotation_translation_tuple_gives_the_same_answer():
    poses, _ = pivotcal.simulate(100, seed=2)
    a = pivotcal.calibrate(poses)
    b = pivotcal.calibrate((poses[:, :3, :3], poses[:, :3, 3]))
    c = pivotcal.calibrate(poses[:, :3, :])  # (N, 3, 4)
    np.testing.assert_array_equal(a.tip, b.tip)
    np.testing.assert_array_equal(a.tip, c.tip)
    assert a.to_json() == b.to_json()


def test_slips_are_found_and_listed():
    poses, truth = pivotcal.simulate(400, outliers=0.1, seed=5)
    cal = pivotcal.calibrate(poses)
    assert set(truth["slipped"]) <= set(cal.outliers.tolist())
    assert cal.poses_rejected >= len(truth["slipped"])
    assert np.linalg.norm(cal.tip - truth["tip"]) < 0.5
    plain = pivotcal.calibrate(poses, robust="none")
    assert plain.poses_used == 400 and plain.rms_distance > cal.rms_distance


def test_a_moving_reference_puts_the_pivot_in_its_frame():
    poses, truth = pivotcal.simulate(400, reference_motion=(100.0, 20.0), seed=3)
    assert truth["frame"] == "Reference" and truth["reference"].shape == (400, 4, 4)
    cal = pivotcal.calibrate(poses, reference=truth["reference"])
    assert cal.frame == "Reference"
    assert np.linalg.norm(cal.tip - truth["tip"]) < 0.5
    assert np.linalg.norm(cal.pivot - truth["pivot"]) < 0.5
    # Digitized in the reference frame, the tip stays on the pivot while both move.
    pts = pivotcal.digitize(cal, poses, reference=truth["reference"])
    assert np.median(np.linalg.norm(pts - truth["pivot"], axis=1)) < 1.0


def test_multi_pivot_finds_both_divots():
    a, ta = pivotcal.simulate(300, seed=1, pivot=[0.0, 0.0, -1000.0])
    b, tb = pivotcal.simulate(300, seed=2, pivot=[60.0, 0.0, -1000.0])
    cal = pivotcal.calibrate(np.concatenate([a, b]), multi_pivot=True)
    assert cal.method == "multi-pivot"
    assert cal.pivots.shape == (2, 3)
    np.testing.assert_allclose(cal.pivots, [ta["pivot"], tb["pivot"]], atol=0.5)
    assert [s[2] for s in cal.segments] == [0, 1]
    assert abs(cal.pivot_distances[0][2] - 60.0) < 0.5
    assert pivotcal.calibrate(a).pivots is None and pivotcal.calibrate(a).segments is None
    # Without multi_pivot the default refuses what one pivot cannot fit, with the cause.
    with pytest.raises(pivotcal.DegenerateError) as e:
        pivotcal.calibrate(np.concatenate([a, b]))
    assert "moved" in e.value.reason and "one pivot cannot fit" in e.value.reason


def test_methods_and_options_reach_the_engine():
    poses, truth = pivotcal.simulate(300, seed=8)
    for m in pivotcal.METHODS:
        cal = pivotcal.calibrate(poses, method=m)
        assert cal.method == m
        assert np.linalg.norm(cal.tip - truth["tip"]) < 2.0, m
    for r in pivotcal.ROBUST:
        assert pivotcal.calibrate(poses, robust=r).robust == r
    with pytest.raises(ValueError, match="one-step"):
        pivotcal.calibrate(poses, method="best")
    with pytest.raises(ValueError, match="trimming and multi-pivot"):
        pivotcal.calibrate(poses, trim=True, multi_pivot=True)
    # A threshold that sigma3 would ignore is refused, not ignored.
    with pytest.raises(ValueError, match="threshold applies to the auto, ransac and irls"):
        pivotcal.calibrate(poses, robust="sigma3", threshold=1.0)
    assert pivotcal.calibrate(poses, robust="ransac", threshold=1.0).robust == "ransac"
    cal = pivotcal.calibrate(poses, method="weighted", trans_noise=0.2, rot_noise_deg=0.02)
    assert cal.method == "weighted"


def test_to_json_is_the_command_output_for_the_same_file(cli, tmp_path):
    rec = tmp_path / "rec.csv"
    cli("simulate", "--poses", "300", "--outliers", "0.05", "--seed", "4", "--out", rec)
    for args, kw in [
        ([], {}),
        (["--robust", "ransac", "--seed", "3"], dict(robust="ransac", seed=3)),
        (["--method", "corrected", "--keep-duplicates"], dict(method="corrected", keep_duplicates=True)),
        (["--trim"], dict(trim=True)),
    ]:
        out = cli("calibrate", rec, "--json", *args).stdout
        assert pivotcal.calibrate(str(rec), **kw).to_json() + "\n" == out, args
    cal = pivotcal.calibrate(rec)  # a pathlib.Path works too
    assert cal.to_dict() == json.loads(cli("calibrate", rec, "--json").stdout)
    # Arrays read from the file give the same answer (only `input` differs).
    poses, _ = pivotcal.read(rec)
    a, b = pivotcal.calibrate(poses).to_dict(), cal.to_dict()
    a.pop("input"), b.pop("input")
    assert a == b


def test_spin_recording_gives_the_shaft(cli, tmp_path):
    rec, spin = tmp_path / "rec.csv", tmp_path / "spin.csv"
    cli("simulate", "--poses", "300", "--out", rec)
    cli("simulate", "--poses", "300", "--cone", "1", "--seed", "9", "--out", spin)
    out = cli("calibrate", rec, "--spin", spin, "--json").stdout
    assert pivotcal.calibrate(rec, spin=spin).to_json() + "\n" == out
    assert pivotcal.calibrate(rec, spin=spin).tip_transform.shape == (4, 4)


def test_digitize_measures_the_pivot(tmp_path):
    poses, truth = pivotcal.simulate(200, noise=0.1, seed=12)
    cal = pivotcal.calibrate(poses)
    pts = pivotcal.digitize(cal, poses)
    assert pts.shape == (200, 3)
    assert np.linalg.norm(pts.mean(axis=0) - truth["pivot"]) < 0.1
    np.testing.assert_allclose(pivotcal.digitize(cal.tip, poses), pts)
    f = tmp_path / "cal.json"
    f.write_text(cal.to_json())
    np.testing.assert_allclose(pivotcal.digitize(f, poses), pts)
    with pytest.raises(ValueError, match="3 coordinates"):
        pivotcal.digitize([1.0, 2.0], poses)


def test_plan_is_the_commands_plan(cli):
    for kw, args in [
        (dict(rot_noise=0.05, cone=30, target_ci=0.2), ["--rot-noise", "0.05", "--cone", "30", "--target-ci", "0.2"]),
        (dict(cone=20, poses=300), ["--cone", "20", "--poses", "300"]),
        (dict(poses=200, target_ci=0.3), ["--poses", "200", "--target-ci", "0.3"]),
    ]:
        want = json.loads(cli("plan", "--noise", "0.25", "--length", "180", "--json", *args).stdout)
        assert pivotcal.plan(0.25, 180, **kw) == want, kw
    with pytest.raises(ValueError, match="plan needs"):
        pivotcal.plan(0.25, 180)
    with pytest.raises(pivotcal.DegenerateError):
        pivotcal.plan(0.25, 180, poses=3, target_ci=1e-6)


def test_simulate_is_seeded_and_truthful():
    a, ta = pivotcal.simulate(100, seed=3, noise=0.0, rot_noise=0.0)
    b, _ = pivotcal.simulate(100, seed=3, noise=0.0, rot_noise=0.0)
    np.testing.assert_array_equal(a, b)
    # Without noise every pose puts the tip exactly on the pivot.
    tips = a[:, :3, :3] @ ta["tip"] + a[:, :3, 3]
    np.testing.assert_allclose(tips, np.tile(ta["pivot"], (100, 1)), atol=1e-9)
    r = a[:, :3, :3]
    np.testing.assert_allclose(r @ r.transpose(0, 2, 1), np.tile(np.eye(3), (100, 1, 1)), atol=1e-12)
    with pytest.raises(ValueError, match="cone"):
        pivotcal.simulate(10, cone=120)


@pytest.mark.parametrize("solve", [pivotcal.pivot_calibration, pivotcal.calibrate])
def test_the_solve_releases_the_gil(solve):
    poses, _ = pivotcal.simulate(300_000, seed=1)
    solve(poses[:1000])
    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-4)
    try:
        # How fast this thread counts alone.
        ticks, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < 0.05:
            ticks += 1
        rate = ticks / (time.perf_counter() - t0)

        done = threading.Event()
        span = {}

        def work():
            # Solves again until the span is long enough to tell (the fast path takes
            # a few milliseconds for these poses).
            t0 = time.perf_counter()
            while time.perf_counter() - t0 < 0.05:
                solve(poses)
            span["solve"] = time.perf_counter() - t0
            done.set()

        t = threading.Thread(target=work)
        ticks = 0
        t.start()
        while not done.is_set():
            ticks += 1  # pure Python: runs only while the solving thread lets go of the GIL
        t.join()
    finally:
        sys.setswitchinterval(old)
    # Held for the whole solve, the GIL would let this loop run for a switch interval
    # (0.1 ms) at most; released, it runs for a good share of it (it shares the cores
    # with the solving threads).
    assert span["solve"] > 0.01, "too fast to tell"
    assert ticks > 0.1 * rate * span["solve"], (ticks, rate, span)


def test_tracker_accuracy_widens_the_covariance_and_says_so(cli, tmp_path):
    poses, _ = pivotcal.simulate(400, noise=0.2, rot_noise=0.02, seed=5)
    plain = pivotcal.calibrate(poses)
    with_acc = pivotcal.calibrate(poses, tracker_accuracy=0.25)
    assert plain.uncertainty["tracker_accuracy"] is None
    assert "noise only" in plain.uncertainty["covers"]
    assert with_acc.uncertainty["tracker_accuracy"] == 0.25
    assert "stated accuracy" in with_acc.uncertainty["covers"]
    assert with_acc.uncertainty == with_acc.to_dict()["uncertainty"]
    # The same answer, a larger covariance: the accuracy adds a positive part.
    np.testing.assert_array_equal(plain.tip, with_acc.tip)
    extra = with_acc.tip_covariance - plain.tip_covariance
    assert np.all(np.linalg.eigvalsh((extra + extra.T) / 2) > 0)
    # The pivot gets at least the constant part, accuracy^2 / 3 per coordinate.
    d = np.diag(with_acc.pivot_covariance - plain.pivot_covariance)
    assert np.all(d >= 0.25**2 / 3 * (1 - 1e-9))
    # The command gives the same covariance for the same poses.
    rec = tmp_path / "rec.csv"
    rows = ["time,x,y,z,qw,qx,qy,qz"]
    from conftest import quaternion
    for i, m in enumerate(poses):
        q = quaternion(m[:3, :3])
        rows.append(",".join(repr(float(v)) for v in [i * 0.02, *m[:3, 3], *q]))
    rec.write_text("\n".join(rows) + "\n")
    j = json.loads(cli("calibrate", rec, "--json", "--tracker-accuracy", "0.25").stdout)
    u = with_acc.uncertainty
    for key in ("method", "groups", "tracker_accuracy", "covers"):
        assert j["uncertainty"][key] == u[key], key
    # The CSV's quaternions round-trip the rotations to the last digit or so.
    assert j["uncertainty"]["correlation_poses"] == pytest.approx(u["correlation_poses"], rel=1e-9)
    np.testing.assert_allclose(j["tip_covariance"], with_acc.tip_covariance, rtol=1e-6, atol=1e-12)
    with pytest.raises(ValueError, match="accuracy"):
        pivotcal.calibrate(poses, tracker_accuracy=-1)


def test_plan_with_tracker_accuracy_has_a_floor():
    plain = pivotcal.plan(0.2, 160, cone=30, target_ci=1.0)
    with_acc = pivotcal.plan(0.2, 160, cone=30, target_ci=1.0, tracker_accuracy=0.25)
    assert plain["accuracy_ci95"] is None
    floor = with_acc["accuracy_ci95"]
    assert 0 < floor < 1.0 and with_acc["poses"] > plain["poses"]
    with pytest.raises(pivotcal.DegenerateError, match="more poses do not shrink"):
        pivotcal.plan(0.2, 160, cone=30, target_ci=floor * 0.9, tracker_accuracy=0.25)
    with pytest.raises(ValueError, match="tracker_accuracy"):
        pivotcal.plan(0.2, 160, cone=30, target_ci=1.0, tracker_accuracy=0)


@pytest.mark.parametrize(
    "kw",
    [
        dict(seed=3),
        dict(outliers=0.2, seed=5),  # slips: the fast path keeps them, as robust="none" does
        dict(poses=12, cone=10, noise=1.0, rot_noise=0.2, seed=8),
    ],
)
def test_the_fast_path_is_the_engines_one_step_calibration(kw):
    poses, _ = pivotcal.simulate(**{"poses": 400, **kw})
    poses = np.concatenate([poses, poses[:5]])  # repeats: both keep them
    tip, pivot, rms = pivotcal.pivot_calibration(poses)
    cal = pivotcal.calibrate(poses, method="one-step", robust="none", keep_duplicates=True)
    assert cal.poses_used == len(poses) and len(cal.outliers) == 0
    scale = max(1.0, float(np.abs(cal.pivot).max()))
    np.testing.assert_allclose(tip.ravel(), cal.tip, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(pivot.ravel(), cal.pivot, rtol=0, atol=1e-9 * scale)
    assert abs(rms - cal.rms_component) <= 1e-9 * max(1.0, rms)
    # Both against the least squares of R_i tip - pivot = -t_i, solved here by numpy.
    r, t = poses[:, :3, :3], poses[:, :3, 3]
    a = np.concatenate([r, -np.tile(np.eye(3), (len(poses), 1, 1))], axis=2).reshape(-1, 6)
    x = np.linalg.lstsq(a, -t.reshape(-1), rcond=None)[0]
    np.testing.assert_allclose(tip.ravel(), x[:3], rtol=0, atol=1e-6 * scale)
    np.testing.assert_allclose(pivot.ravel(), x[3:], rtol=0, atol=1e-6 * scale)

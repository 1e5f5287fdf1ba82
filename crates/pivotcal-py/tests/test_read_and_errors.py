"""pivotcal.read on every format the command reads (files written here from known poses),
and the errors: typed, with the file and line, never a crash."""
import ast
import os

import numpy as np
import pytest

import pivotcal
from conftest import quaternion

S = 0.7071067811865476  # sin 45 deg


@pytest.fixture
def known():
    poses, _ = pivotcal.simulate(6, seed=21, noise=0.0, rot_noise=0.0)
    return poses, np.arange(6) * 0.05 + 10.0


def close(a, b, atol=1e-6):
    np.testing.assert_allclose(a, b, rtol=0, atol=atol)


def num(x):
    return repr(float(x))


def rows16(m):
    return " ".join(num(x) for x in m.reshape(-1))


def test_table_with_quaternions_and_times(tmp_path, known):
    poses, times = known
    lines = ["time,x,y,z,qx,qy,qz,qw"]  # scalar last: the order comes from the names
    for m, t in zip(poses, times):
        w, x, y, z = quaternion(m[:3, :3])
        lines.append(",".join(map(num, [t, *m[:3, 3], x, y, z, w])))
    f = tmp_path / "rec.csv"
    f.write_text("\n".join(lines) + "\n")
    p, t = pivotcal.read(f)
    assert p.shape == (6, 4, 4) and p.dtype == np.float64
    close(p, poses, 1e-9)
    close(t, times)


def test_headerless_rows_need_columns(tmp_path, known):
    poses, _ = known
    f = tmp_path / "rows.txt"
    f.write_text("".join(rows16(m) + "\n" for m in poses))
    p, t = pivotcal.read(f)
    close(p, poses)
    assert np.isnan(t).all()


def test_matrix_directory(tmp_path, known):
    poses, _ = known
    d = tmp_path / "matrices"
    d.mkdir()
    for i, m in enumerate(poses):
        (d / f"{i:03d}.txt").write_text("\n".join(" ".join(map(num, r)) for r in m) + "\n")
    p, _ = pivotcal.read(d)
    close(p, poses)
    p, _ = pivotcal.read(d, format="matrix-dir")
    close(p, poses)


def test_plus_sequence_file_with_status_and_reference(tmp_path, known):
    poses, times = known
    ref = np.eye(4)
    ref[:3, :3] = np.diag([1.0, -1.0, -1.0])  # Rx(180)
    ref[:3, 3] = [0.0, 0.0, -1000.0]
    head = (
        "ObjectType = Image\nNDims = 3\nBinaryData = True\nCompressedData = False\n"
        f"DimSize = 0 0 {len(poses)}\nElementType = MET_UCHAR\n"
    )
    body = []
    for i, (m, t) in enumerate(zip(poses, times)):
        status = "INVALID" if i == 2 else "OK"
        body.append(f"Seq_Frame{i:04d}_StylusToTrackerTransform = {rows16(ref @ m)}")
        body.append(f"Seq_Frame{i:04d}_StylusToTrackerTransformStatus = {status}")
        body.append(f"Seq_Frame{i:04d}_ReferenceToTrackerTransform = {rows16(ref)}")
        body.append(f"Seq_Frame{i:04d}_ReferenceToTrackerTransformStatus = OK")
        body.append(f"Seq_Frame{i:04d}_Timestamp = {num(t)}")
    f = tmp_path / "rec.igs.mha"
    f.write_text(head + "\n".join(body) + "\nElementDataFile = LOCAL\n")
    keep = [0, 1, 3, 4, 5]
    with pytest.raises(pivotcal.FormatError, match="Reference"):
        pivotcal.read(f)  # two tools: which one?
    p, t = pivotcal.read(f, tool="Stylus")
    close(p, (ref @ poses)[keep])
    close(t, times[keep])
    p, _ = pivotcal.read(f, tool="Stylus", reference="Reference")
    close(p, poses[keep])
    cal = pivotcal.calibrate(f, tool="Stylus", reference="Reference")
    assert cal.frame == "Reference" and cal.units == "mm" and cal.outliers.tolist() == [2]


def test_ndi_csv(tmp_path):
    text = (
        "#Tools,ToolInfo,Frame#,PortHandle,Face#,TransformStatus,Q0,Qx,Qy,Qz,Tx,Ty,Tz,Error,#Markers\n"
        f"1,8700340 s/n:3A0C1C00,1042,Port:1,0,OK,{S},0,0,{S},10.5,-3,-1500,0.11,3\n"
        "1,8700340 s/n:3A0C1C00,1043,Port:1,0,Missing,,,,,,,,,3\n"
        "1,8700340 s/n:3A0C1C00,1044,Port:1,0,OK,0,1,0,0,1,2,3,0.11,3\n"
    )
    f = tmp_path / "ndi.csv"
    f.write_text(text)
    p, _ = pivotcal.read(f)
    assert p.shape == (2, 4, 4)
    close(p[0, :3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]])
    close(p[0, :3, 3], [10.5, -3, -1500])
    close(p[1, :3, :3], np.diag([1.0, -1.0, -1.0]))


def test_motive_csv(tmp_path):
    head = (
        "Format Version,1.23,Take Name,T,Capture Frame Rate,120.000000,Export Frame Rate,120.000000,"
        "Total Frames in Take,2,Total Exported Frames,2,Rotation Type,Quaternion,Length Units,Millimeters,"
        "Coordinate Space,Global\n\n"
        ",Type," + "Rigid Body," * 8 + "\n"
        ",Name," + "Stylus," * 8 + "\n"
        ",ID," + "1," * 8 + "\n"
        ",,Rotation,Rotation,Rotation,Rotation,Position,Position,Position,Mean Marker Error,\n"
        "Frame,Time (Seconds),X,Y,Z,W,X,Y,Z,\n"
    )
    f = tmp_path / "take.csv"
    f.write_text(head + f"0,0.000000,0,0,{S},{S},10.5,-3,-1500,0.0002\n1,0.008333,,,,,,,,\n2,0.016667,1,0,0,0,1,2,3,0.0002\n")
    p, t = pivotcal.read(f)
    assert p.shape == (2, 4, 4)
    close(p[0, :3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]])
    close(t, [0.0, 0.016667])


def test_ros_csv(tmp_path):
    f = tmp_path / "pose.csv"
    f.write_text(
        "%time,field.header.seq,field.header.stamp,field.header.frame_id,field.pose.position.x,field.pose.position.y,"
        "field.pose.position.z,field.pose.orientation.x,field.pose.orientation.y,field.pose.orientation.z,field.pose.orientation.w\n"
        f"1700000000123456789,0,1700000000100000000,world,0.0105,-0.003,-1.5,0.0,0.0,{S},{S}\n"
    )
    p, t = pivotcal.read(f)
    close(p[0, :3, 3], [0.0105, -0.003, -1.5])
    close(t, [1_700_000_000.1], atol=1e-5)
    with pytest.raises(pivotcal.DegenerateError):
        pivotcal.calibrate(f)


def test_json_lines(tmp_path, known):
    poses, times = known
    lines = []
    for m, t in zip(poses, times):
        lines.append('{"matrix": [%s], "time": %r}' % (", ".join(map(num, m.reshape(-1))), float(t)))
    f = tmp_path / "poses.jsonl"
    f.write_text("\n".join(lines) + "\n")
    p, t = pivotcal.read(f)
    close(p, poses)
    close(t, times)


def test_mat_file(tmp_path, known):
    import scipy.io as scipy_io  # installed by .ci/run
    poses, _ = known
    f = tmp_path / "poses.mat"
    # MATLAB's usual layout: a 4x4xN array of poses.
    scipy_io.savemat(f, {"T": np.transpose(poses, (1, 2, 0))})
    p, _ = pivotcal.read(f)
    close(p, poses)


def test_every_format_is_covered_above():
    assert set(pivotcal.FORMATS) == {
        "table", "matrix-dir", "plus", "ndi", "motive", "ros", "jsonl", "mat",
    }


def test_format_error_names_file_and_line(tmp_path):
    f = tmp_path / "bad.csv"
    f.write_text("x,y,z,qw,qx,qy,qz\n1,2,3,1,0,0,0\n1,2,3,0.5,0,0,0\n")
    with pytest.raises(pivotcal.FormatError) as e:
        pivotcal.read(f)
    assert isinstance(e.value, ValueError)
    assert e.value.file == str(f) and e.value.line == 3
    assert "quaternion norm" in str(e.value)
    with pytest.raises(pivotcal.FormatError) as e:
        pivotcal.calibrate(f)
    assert e.value.line == 3
    with pytest.raises(pivotcal.FormatError) as e:
        pivotcal.read(tmp_path / "missing.csv")
    assert e.value.line is None and "cannot open" in str(e.value)
    with pytest.raises(ValueError, match="formats: "):
        pivotcal.read(f, format="excel")


def test_degenerate_error_carries_the_reason():
    poses, _ = pivotcal.simulate(50, cone=0.0, spin=180.0)  # spun about the shaft only
    with pytest.raises(pivotcal.DegenerateError) as e:
        pivotcal.calibrate(poses)
    assert isinstance(e.value, ValueError)
    assert "single axis" in e.value.reason
    assert e.value.reason in str(e.value)


@pytest.mark.parametrize(
    "bad, words",
    [
        (np.zeros((0, 4, 4)), None),
        (np.eye(4), None),  # one pose
        (np.eye(4)[None].repeat(2, 0), None),
        (np.full((10, 4, 4), np.nan), "not a finite number"),
        (np.zeros((10, 4, 4)), "bottom row"),
        (np.zeros((10, 3, 3)), "shape"),
        (np.zeros((5, 4)), "shape"),
        (np.zeros(7), "shape"),
        ([[1, 2], [3]], "array of poses"),
        ("not a file.csv", "cannot open"),
        ((np.zeros((4, 3, 3)), np.zeros((5, 3))), "t must have shape"),
        (None, None),
        (object(), None),
    ],
)
def test_bad_input_is_a_value_error(bad, words):
    with pytest.raises(ValueError) as e:
        pivotcal.calibrate(bad)
    if words:
        assert words in str(e.value)
    with pytest.raises(ValueError):
        pivotcal.pivot_calibration(bad)


def test_a_scaled_matrix_or_reflection_is_refused_by_index():
    poses, _ = pivotcal.simulate(20)
    bad = poses.copy()
    bad[7, :3, :3] *= 2.0
    with pytest.raises(ValueError, match=r"poses\[7\] \(of 20\).*orthonormal"):
        pivotcal.calibrate(bad)
    bad = poses.copy()
    bad[3, :3, 0] *= -1.0
    with pytest.raises(ValueError, match=r"tracking_matrices\[3\] \(of 20\).*reflection"):
        pivotcal.pivot_calibration(bad)
    with pytest.raises(ValueError, match="one reference pose per tool pose"):
        pivotcal.calibrate(poses, reference=poses[:5])


def test_other_dtypes_and_layouts_are_converted():
    poses, _ = pivotcal.simulate(100)
    a = pivotcal.calibrate(poses).tip
    np.testing.assert_allclose(pivotcal.calibrate(poses.astype(np.float32)).tip, a, atol=0.05)
    fortran = np.asfortranarray(poses)
    np.testing.assert_array_equal(pivotcal.calibrate(fortran).tip, a)
    np.testing.assert_array_equal(pivotcal.calibrate(poses[::1].tolist()).tip, a)


def test_stubs_declare_every_public_name():
    stub = os.path.join(os.path.dirname(pivotcal.__file__), "__init__.pyi")
    tree = ast.parse(open(stub, encoding="utf-8").read())
    declared = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            declared.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            declared.add(node.target.id)
    assert set(pivotcal.__all__) <= declared, set(pivotcal.__all__) - declared
    cal = [n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "Calibration"][0]
    members = {n.name for n in cal.body if isinstance(n, ast.FunctionDef)}
    public = {m for m in dir(pivotcal.Calibration) if not m.startswith("_")}
    assert public <= members, public - members

"""Calibration.report: the page of ``pivotcal calibrate --report``, written from Python."""
import re

import numpy as np
import pytest

import pivotcal

# The figures every page of a single-pivot calibration draws, by element id.
FIGURES = ["fig-residuals", "fig-histogram", "fig-coverage", "fig-ellipsoid"]


def figures(html):
    return re.findall(r'<figure id="([a-z-]+)">', html)


def without_date(html):
    """The page without its footer's date, which changes with the minute it is written."""
    return re.sub(r" on \d{4}-\d\d-\d\d \d\d:\d\d UTC", "", html)


def test_report_writes_the_page_with_its_figures(tmp_path):
    poses, truth = pivotcal.simulate(400, noise=0.2, seed=7)
    cal = pivotcal.calibrate(poses)
    path = tmp_path / "page.html"
    assert cal.report(path) is None
    html = path.read_text(encoding="utf-8")
    assert html.startswith("<!DOCTYPE html>") and html.rstrip().endswith("</html>")
    for f in FIGURES:
        assert f in figures(html), f"{f} missing from {figures(html)}"
    assert html.count("<svg") >= len(FIGURES)
    # The tip on the page is the calibration's, to the page's four decimals, and the
    # simulation's truth is within its 95% radius of it.
    m = re.search(r'<span class="num" id="tip">([^<]+)</span>', html)
    shown = np.array([float(v) for v in m.group(1).split()])
    np.testing.assert_allclose(shown, cal.tip, atol=5e-5)
    assert np.linalg.norm(shown - truth["tip"]) < 1.0
    # Self-contained: nothing fetched from elsewhere.
    assert not re.search(r'(src|href)="(https?:)?//', html)


def test_report_is_the_commands_page_for_the_same_file(cli, tmp_path):
    rec = tmp_path / "rec.csv"
    cli("simulate", "--poses", "300", "--seed", "4", "--out", rec)
    cli("calibrate", rec, "--report", tmp_path / "cli.html")
    pivotcal.calibrate(str(rec)).report(str(tmp_path / "py.html"))
    a = (tmp_path / "cli.html").read_text(encoding="utf-8")
    b = (tmp_path / "py.html").read_text(encoding="utf-8")
    assert figures(a) == figures(b) and len(figures(a)) >= len(FIGURES)
    # The same page but for how each says to give the tracker's accuracy.
    cli_advice, py_advice = "give --tracker-accuracy MM", "pass tracker_accuracy=MM to calibrate"
    assert cli_advice in a and "--tracker-accuracy" not in b and py_advice in b
    assert without_date(a) == without_date(b).replace(py_advice, cli_advice)


def test_report_of_several_divots_shows_every_pivot(tmp_path):
    a, _ = pivotcal.simulate(300, seed=1, pivot=[0.0, 0.0, -1000.0])
    b, _ = pivotcal.simulate(300, seed=2, pivot=[60.0, 0.0, -1000.0])
    c, _ = pivotcal.simulate(300, seed=3, pivot=[0.0, 45.0, -1000.0])
    cal = pivotcal.calibrate(np.concatenate([a, b, c]), multi_pivot=True)
    path = tmp_path / "divots.html"
    cal.report(path)
    html = path.read_text(encoding="utf-8")
    assert "fig-divots" in figures(html)
    pivots = html[html.index('id="pivots"') : html.index("</table>", html.index('id="pivots"'))]
    assert pivots.count("<tr>") == 1 + 3, "a header and one row per pivot"
    dist = html[html.index('id="distances"') :]
    for i, j, d in cal.pivot_distances:
        assert f"{d:.4f}" in dist, (i, j, d)


def test_report_to_a_directory_that_does_not_exist_names_it(tmp_path):
    poses, _ = pivotcal.simulate(100, seed=1)
    cal = pivotcal.calibrate(poses)
    bad = tmp_path / "no-such-dir" / "page.html"
    with pytest.raises(OSError, match="no-such-dir"):
        cal.report(bad)

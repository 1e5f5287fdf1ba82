"""Writes MATLAB MAT-files of poses in every layout pivotcal reads, with scipy's savemat.

Usage: make_mat_fixtures.py POSES.txt OUTDIR

POSES.txt holds one tool-to-tracker pose per line as 16 numbers, a row-major 4x4
matrix (from a simulation with a known tip). The files written, each holding those
poses (pose 5, counting from 0, replaced by NaN, a lost tool, in stacked_4n.mat):

  pages_4x4xn_v5.mat   T, 4 x 4 x n, uncompressed (MATLAB -v6)
  pages_4x4xn_v7.mat   T, 4 x 4 x n, compressed (MATLAB -v7)
  pages_3x4xn.mat      T, 3 x 4 x n
  stacked_4n.mat       T, 4n x 4
  stacked_3n.mat       T, 3n x 4
  rows16_row.mat       T, n x 16, each row reshape(T', 1, 16) (row-major)
  rows16_col.mat       T, n x 16, each row T(:)' (column-major)
  rows7_wxyz.mat       P, n x 7, x y z qw qx qy qz
  rows7_xyzw.mat       P, n x 7, x y z qx qy qz qw
  several.mat          stylus and reference (4 x 4 x n each), rate (scalar), note (text)
"""
import sys

import numpy as np
from scipy.io import savemat
from scipy.spatial.transform import Rotation


def main():
    src, out = sys.argv[1], sys.argv[2]
    m = np.loadtxt(src, ndmin=2).reshape(-1, 4, 4)  # m[k] is pose k, row-major
    n = len(m)
    pages = np.transpose(m, (1, 2, 0))  # 4 x 4 x n
    save = lambda name, d, compress=True: savemat(
        f"{out}/{name}", d, do_compression=compress, oned_as="column"
    )
    save("pages_4x4xn_v5.mat", {"T": pages}, compress=False)
    save("pages_4x4xn_v7.mat", {"T": pages})
    save("pages_3x4xn.mat", {"T": pages[:3]})
    stacked = m.reshape(4 * n, 4).copy()
    stacked[20:24] = np.nan  # pose 5: the tool was lost
    save("stacked_4n.mat", {"T": stacked})
    save("stacked_3n.mat", {"T": m[:, :3, :].reshape(3 * n, 4)})
    save("rows16_row.mat", {"T": m.reshape(n, 16)})
    save("rows16_col.mat", {"T": np.transpose(m, (0, 2, 1)).reshape(n, 16)})
    xyzw = Rotation.from_matrix(m[:, :3, :3]).as_quat()  # scalar last
    t = m[:, :3, 3]
    wxyz = np.column_stack([xyzw[:, 3], xyzw[:, :3]])
    save("rows7_wxyz.mat", {"P": np.column_stack([t, wxyz])})
    save("rows7_xyzw.mat", {"P": np.column_stack([t, xyzw])})
    reference = np.repeat(np.eye(4)[:, :, None], n, axis=2)
    save(
        "several.mat",
        {"stylus": pages, "reference": reference, "rate": 60.0, "note": "pivot, divot 1"},
    )


if __name__ == "__main__":
    main()

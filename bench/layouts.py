#!/usr/bin/env python3
"""Writes the same recording in the other layouts the speed targets compare with the CSV
that `pivotcal simulate` writes: a whitespace-separated table (the same text with blanks
for commas) and a PLUS sequence metafile (.igs.mha: a row-major 4x4 matrix, a status and
a timestamp per frame, as PLUS writes them).

Usage: bench/layouts.py IN.csv OUT.txt OUT.igs.mha
"""
import sys


def quat_to_rows(w, x, y, z):
    return (
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def main():
    src, txt, mha = sys.argv[1:4]
    with open(src) as f, open(txt, "w") as out:
        for line in f:
            out.write(line.replace(",", " "))
    with open(src) as f:
        next(f)
        rows = [line.rstrip("\n").split(",") for line in f]
    with open(mha, "w") as out:
        out.write(
            "ObjectType = Image\nNDims = 3\nAnatomicalOrientation = RAI\nBinaryData = True\n"
            "BinaryDataByteOrderMSB = False\nCenterOfRotation = 0 0 0\nCompressedData = False\n"
            f"DimSize = 0 0 {len(rows)}\nElementNumberOfChannels = 1\nElementSpacing = 1 1 1\n"
            "ElementType = MET_UCHAR\nOffset = 0 0 0\nTransformMatrix = 1 0 0 0 1 0 0 0 1\n"
        )
        for i, r in enumerate(rows):
            t, x, y, z, qw, qx, qy, qz = (float(v) for v in r)
            m = quat_to_rows(qw, qx, qy, qz)
            cells = []
            for k, row in enumerate(m):
                cells += [f"{v:.6f}" for v in row]
                cells.append(f"{(x, y, z)[k]:.4f}")
            cells += ["0", "0", "0", "1"]
            out.write(f"Seq_Frame{i:04d}_StylusToTrackerTransform = {' '.join(cells)}\n")
            out.write(f"Seq_Frame{i:04d}_StylusToTrackerTransformStatus = OK\n")
            out.write(f"Seq_Frame{i:04d}_Timestamp = {t:.4f}\n")
        out.write("ElementDataFile = LOCAL\n")


if __name__ == "__main__":
    main()

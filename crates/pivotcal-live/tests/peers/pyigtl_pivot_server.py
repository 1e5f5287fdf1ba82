#!/usr/bin/env python3
"""A pyigtl OpenIGTLink server streaming a stylus pivoting about a known point.

Used by the pivotcal-live tests as a peer we did not write: pyigtl packs the messages
(header, v3 extended header and metadata, CRC-64). Prints "PORT <n>" once listening on
an ephemeral loopback port, waits (bounded) for one client, sends the poses, then
stops by itself.

Ground truth: every stylus pose satisfies R * tip + t = pivot (+ noise), with the pivot
fixed in the tracker frame, or, with --reference, fixed in the frame of a reference that
moves (100 mm, 20 deg over the recording) and is sent at half the stylus rate. With
--slip-fraction, that fraction of the poses has the tip slipped out of the divot.
"""
import argparse
import math
import sys
import time

import numpy as np
import pyigtl


def rot(axis, angle):
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    C = 1 - c
    return np.array([
        [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
        [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
        [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
    ])


def pivot_pose(i, n, tip, pivot, rng, noise):
    s = i / n
    azimuth = 2 * math.pi * 7 * s
    tilt = math.radians(35) * (0.3 + 0.7 * abs(math.sin(3 * math.pi * s)))
    spin = 2 * math.pi * 3 * s
    r = rot([math.cos(azimuth), math.sin(azimuth), 0], tilt) @ rot([0, 0, 1], spin)
    t = pivot - r @ tip + rng.normal(0, noise, 3)
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = t
    return m


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tip", type=float, nargs=3, required=True)
    ap.add_argument("--pivot", type=float, nargs=3, required=True)
    ap.add_argument("--poses", type=int, default=300)
    ap.add_argument("--rate", type=float, default=200.0)
    ap.add_argument("--header-version", type=int, default=1, choices=[1, 2])
    ap.add_argument("--invalid-every", type=int, default=0,
                    help="every K-th stylus message carries TransformStatus=INVALID and a wrong matrix")
    ap.add_argument("--device", default="StylusToTracker")
    ap.add_argument("--reference", default=None)
    ap.add_argument("--noise", type=float, default=0.1)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--dump", default=None,
                    help="append each stylus pose sent to this file, one line per message: "
                         "index,timestamp and the 12 numbers of the 3x4 matrix (flushed as sent)")
    ap.add_argument("--slip-fraction", type=float, default=0.0,
                    help="this fraction of stylus poses (status OK) has the tip slipped 2-20 mm out of the divot")
    a = ap.parse_args()

    server = pyigtl.OpenIGTLinkServer(port=0, local_server=True)
    print("PORT", server.server_address[1], flush=True)
    deadline = time.time() + 20
    while not server.is_connected():
        if time.time() > deadline:
            print("no client connected", file=sys.stderr)
            server.stop()
            return 1
        time.sleep(0.01)
    time.sleep(0.2)

    rng = np.random.default_rng(a.seed)
    tip = np.array(a.tip)
    pivot = np.array(a.pivot)
    t0 = time.time()
    dump = open(a.dump, "w") if a.dump else None
    for i in range(a.poses):
        now = t0 + i / a.rate
        stylus_in_ref = pivot_pose(i, a.poses, tip, pivot, rng, a.noise)
        if a.reference:
            s = i / a.poses
            ref = np.eye(4)
            ref[:3, :3] = rot([0.3, 1.0, 0.2], math.radians(20) * s)
            ref[:3, 3] = np.array([-40.0, 10.0, 0.0]) + np.array([100.0, 0.0, 0.0]) * s
            stylus = ref @ stylus_in_ref
            if i % 2 == 0:
                m = pyigtl.TransformMessage(ref, device_name=a.reference, timestamp=now)
                m.header_version = a.header_version
                if a.header_version > 1:
                    m.metadata = {"TransformStatus": "OK"}
                server.send_message(m, wait=False)
        else:
            stylus = stylus_in_ref
        meta = {"TransformStatus": "OK"}
        if a.slip_fraction and rng.random() < a.slip_fraction:
            d = rng.normal(size=3)
            stylus = stylus.copy()
            stylus[:3, 3] += d / np.linalg.norm(d) * rng.uniform(2.0, 20.0)
        if a.invalid_every and i % a.invalid_every == a.invalid_every - 1:
            stylus = stylus.copy()
            stylus[:3, 3] += 500.0  # an invalid pose, far off: must be dropped
            meta = {"TransformStatus": "INVALID"}
        m = pyigtl.TransformMessage(stylus, device_name=a.device, timestamp=now)
        m.header_version = a.header_version
        if a.header_version > 1:
            m.metadata = meta
        if dump:
            dump.write(",".join([str(i), repr(now)] + [repr(float(v)) for v in stylus[:3, :].flatten()]) + "\n")
            dump.flush()
        server.send_message(m, wait=False)
        while len(server.outgoing_messages) > 50:
            time.sleep(0.001)
        delay = t0 + (i + 1) / a.rate - time.time()
        if delay > 0:
            time.sleep(delay)
    while server.outgoing_messages:
        time.sleep(0.01)
    time.sleep(0.5)
    server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())

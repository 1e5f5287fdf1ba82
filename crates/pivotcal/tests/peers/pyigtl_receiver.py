#!/usr/bin/env python3
"""A pyigtl OpenIGTLink server that receives one TRANSFORM, as 3D Slicer's connector in
server mode does, for the tests of `pivotcal send` and `calibrate --live --send`.

pyigtl unpacks the message (header, CRC-64, body): a peer we did not write. Prints
"PORT <n>" once listening on an ephemeral loopback port, waits (bounded) for a message
of the device named by --device, prints "RECEIVED <json>" with its type, device name and
4x4 matrix, then exits (exit 1 with "NOTHING" when nothing arrived in time).

With --stream N, it first streams N poses of a stylus pivoting about --pivot with its
tip at --tip (the motion of pivotcal-live's pyigtl_pivot_server.py) to the first client,
and takes the TRANSFORM on a later connection of its own: each connection gets its own
handler thread.
"""
import argparse
import importlib.util
import json
import os
import socketserver
import sys
import time

import numpy as np
import pyigtl


class ThreadingServer(socketserver.ThreadingMixIn, pyigtl.OpenIGTLinkServer):
    daemon_threads = True


def pivot_motion():
    here = os.path.dirname(os.path.abspath(__file__))
    path = os.path.join(here, "..", "..", "..", "pivotcal-live", "tests", "peers",
                        "pyigtl_pivot_server.py")
    spec = importlib.util.spec_from_file_location("pyigtl_pivot_server", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.pivot_pose


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="StylusTipToStylus")
    ap.add_argument("--timeout", type=float, default=30.0)
    ap.add_argument("--stream", type=int, default=0)
    ap.add_argument("--tip", type=float, nargs=3, default=[12.5, -3.0, 160.0])
    ap.add_argument("--pivot", type=float, nargs=3, default=[100.0, 50.0, -1200.0])
    ap.add_argument("--rate", type=float, default=300.0)
    a = ap.parse_args()

    server = ThreadingServer(port=0, local_server=True)
    print("PORT", server.server_address[1], flush=True)
    deadline = time.time() + a.timeout

    if a.stream:
        pivot_pose = pivot_motion()
        while not server.is_connected():
            if time.time() > deadline:
                print("NOTHING no client connected", flush=True)
                server.stop()
                return 1
            time.sleep(0.01)
        time.sleep(0.2)
        rng = np.random.default_rng(3)
        tip, pivot = np.array(a.tip), np.array(a.pivot)
        t0 = time.time()
        for i in range(a.stream):
            m = pivot_pose(i, a.stream, tip, pivot, rng, 0.1)
            msg = pyigtl.TransformMessage(m, device_name="StylusToTracker", timestamp=t0 + i / a.rate)
            server.send_message(msg, wait=False)
            while len(server.outgoing_messages) > 50:
                time.sleep(0.001)
            delay = t0 + (i + 1) / a.rate - time.time()
            if delay > 0:
                time.sleep(delay)

    left = deadline - time.time()
    message = server.wait_for_message(a.device, timeout=max(left, 0.0))
    if message is None:
        print("NOTHING", flush=True)
        server.stop()
        return 1
    matrix = np.asarray(message.matrix, dtype=float)
    print("RECEIVED", json.dumps({
        "type": message.message_type,
        "device": message.device_name,
        "matrix": matrix.tolist(),
    }), flush=True)
    server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""pivotcal.pivot_calibration against scikit-surgerycalibration's, side by side in one
run, on the same 1,000,000 poses already in memory (an (N, 4, 4) float64 array).

Usage (from the repository root; the package built in release mode):

    python3 -m pip install ./crates/pivotcal-py scikit-surgerycalibration
    python3 bench/pivot_calibration_1m.py [POSES] [RUNS]

Prints the best wall and CPU time of RUNS calls of each, the ratios, the load average, both answers' distance to
the simulation's true tip, and how far the two answers are apart.
"""
import os
import sys
import time

import numpy as np

import pivotcal
from sksurgerycalibration.algorithms.pivot import pivot_calibration as sk_pivot_calibration


def best(f, poses, runs):
    """Best wall time and best CPU time (all threads) of `runs` calls, and the answer."""
    wall, cpu, out = [], [], None
    for _ in range(runs):
        t0, c0 = time.perf_counter(), time.process_time()
        out = f(poses)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return min(wall), min(cpu), out


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 1_000_000
    runs = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    poses, truth = pivotcal.simulate(n, noise=0.2, rot_noise=0.02, seed=42)
    print(f"{n} poses in memory ({poses.nbytes / 2**20:.0f} MiB), best of {runs} runs each")
    t_pc, c_pc, (tip_pc, piv_pc, e_pc) = best(pivotcal.pivot_calibration, poses, runs)
    t_sk, c_sk, (tip_sk, piv_sk, e_sk) = best(sk_pivot_calibration, poses, runs)
    print(f"pivotcal.pivot_calibration:              {t_pc:8.4f} s wall {c_pc:8.4f} s CPU  residual_error {e_pc:.6f}")
    print(f"sksurgerycalibration pivot_calibration:  {t_sk:8.4f} s wall {c_sk:8.4f} s CPU  residual_error {e_sk:.6f}")
    print(f"pivotcal is {t_sk / t_pc:.1f}x faster (wall), {c_sk / c_pc:.1f}x less CPU time")
    print(f"load average during the run: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    true_tip = truth["tip"].reshape(3, 1)
    print(f"tip error vs truth: pivotcal {np.linalg.norm(tip_pc - true_tip):.6f}, "
          f"sksurgery {np.linalg.norm(tip_sk - true_tip):.6f}")
    print(f"answers apart: tip {np.abs(tip_pc - tip_sk).max():.2e}, pivot {np.abs(piv_pc - piv_sk).max():.2e}, "
          f"residual_error {abs(e_pc - e_sk):.2e}")


if __name__ == "__main__":
    main()

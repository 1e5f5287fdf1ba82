"""Timing helpers shared by the bench scripts: runs commands interleaved (A B C A B C
...) so that a load that comes and goes on a shared machine falls on all of them alike,
and reports each command's median wall time, median CPU time (user + system of the
process and its threads) and peak resident memory, from the kernel's accounting of the
child (os.wait4), not from a timer inside the program.
"""
import os
import statistics
import subprocess
import time


def run_once(cmd):
    """Wall seconds and CPU seconds of one run of `cmd` (output discarded)."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} exited {p.returncode}")
    return wall, ru.ru_utime + ru.ru_stime


def peak_rss_kib(cmd):
    """Peak resident memory (KiB) of one run of `cmd`, from GNU time: the rusage of a
    child forked from Python counts Python's own pages before the exec."""
    out = subprocess.run(["/usr/bin/time", "-f", "%M", *cmd], stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True, check=True).stderr
    return int(out.strip().splitlines()[-1])


def interleaved(cmds, runs, warmup=1):
    """Runs every command of `cmds` (name -> argv) `runs` times, interleaved, after
    `warmup` untimed rounds; returns name -> dict(wall, cpu) of medians, the wall times,
    and the peak RSS of one more run (KiB)."""
    for _ in range(warmup):
        for cmd in cmds.values():
            run_once(cmd)
    samples = {name: [] for name in cmds}
    for _ in range(runs):
        for name, cmd in cmds.items():
            samples[name].append(run_once(cmd))
    return {
        name: {
            "wall": statistics.median(s[0] for s in v),
            "cpu": statistics.median(s[1] for s in v),
            "rss_kib": peak_rss_kib(cmds[name]),
            "walls": [s[0] for s in v],
        }
        for name, v in samples.items()
    }


def load():
    """The 1-minute load average and the core count, as one phrase."""
    return f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"


SKSURGERY = r"""
import sys, time, resource
import numpy as np
from scipy.spatial.transform import Rotation
from sksurgerycalibration.algorithms import pivot as p
t0, c0 = time.perf_counter(), time.process_time()
data = np.loadtxt(sys.argv[1], delimiter=",", skiprows=1, ndmin=2)
n = data.shape[0]
mats = np.zeros((n, 4, 4))
# Columns: time,x,y,z,qw,qx,qy,qz; scipy wants x,y,z,w.
mats[:, :3, :3] = Rotation.from_quat(data[:, [5, 6, 7, 4]]).as_matrix()
mats[:, :3, 3] = data[:, 1:4]
mats[:, 3, 3] = 1.0
tip, pivot, rms = p.pivot_calibration(mats)
t1, c1 = time.perf_counter(), time.process_time()
print(t1 - t0, c1 - c0, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, *tip.ravel())
"""


def sksurgery(csv, runs=1):
    """scikit-surgerycalibration on `csv` (numpy.loadtxt, the 4x4 matrices, its
    pivot_calibration), timed inside Python from the load to the answer (interpreter
    start and imports excluded, to its advantage): best wall and CPU time (all its
    threads) of `runs`, peak RSS (KiB), tip; None when it is not installed."""
    try:
        subprocess.run(["python3", "-c", "import sksurgerycalibration, scipy"], check=True,
                       capture_output=True)
    except (subprocess.CalledProcessError, FileNotFoundError):
        return None
    best, cpu, rss, tip = None, None, 0, None
    for _ in range(runs):
        out = subprocess.run(["python3", "-c", SKSURGERY, csv], check=True,
                             capture_output=True, text=True).stdout.split()
        secs, cpu_secs = float(out[0]), float(out[1])
        rss = max(rss, int(out[2]))
        tip = [float(x) for x in out[3:6]]
        best = secs if best is None else min(best, secs)
        cpu = cpu_secs if cpu is None else min(cpu, cpu_secs)
    return {"wall": best, "cpu": cpu, "rss_kib": rss, "tip": tip}

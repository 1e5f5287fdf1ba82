"""What the live views cost: `calibrate --live` fed by a VRPN tracker at a fixed rate
(1 kHz by default), run four ways, interleaved, and the CPU time of each run (user +
system, from the kernel's accounting of the child, os.wait4):

  plain     stderr is a pipe: the plain status lines
  terminal  stderr is a pseudo-terminal of 80x24: the view redrawn in place
  report    stderr is a pipe, and --report writes the report page at the end
  browser   --view, with a client asking /live three times a second as the page does;
            at the end the page becomes the report, so it is compared with `report`

The tracker is the example `paced_vrpn` (a simulated hand pivoting, sent on a fixed
schedule), so every run sees the same poses at the same rate and stops after the same
count of them (`--poses`, rate x seconds). The figure that matters is what a view adds
to the run without it: in CPU seconds, as a share of that run's CPU time, and as a share
of one core over the run. The terminal's bytes and the page's fragments are counted too
(redraws a second). Most of a live run's CPU time is its periodic full calibrations, which
vary from run to run by more than a view costs; a profile (`perf record -e cpu-clock`)
of one terminal run shows the view's own functions directly.

Usage: python3 bench/views.py [RATE_HZ] [SECONDS] [RUNS]    (defaults 1000 20 5)
"""
import os
import pty
import re
import signal
import statistics
import struct
import subprocess
import sys
import termios
import fcntl
import threading
import time
import urllib.request

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, "target", "release", "pivotcal")
SERVER = os.path.join(ROOT, "target", "release", "examples", "paced_vrpn")


def tracker(rate, seconds):
    """Starts the paced tracker with a few seconds of poses to spare; returns it and its port."""
    poses = int(rate * (seconds + 5))
    p = subprocess.Popen([SERVER, str(poses), str(rate)], stdout=subprocess.PIPE,
                         stderr=subprocess.DEVNULL, text=True)
    return p, int(p.stdout.readline())


def command(port, seconds, extra):
    # A count of poses, not --seconds, stops each run: every run then calibrates the
    # same poses (the live calibration's full solves fall at the same counts), and only
    # what a view does differs.
    poses = int(RATE * seconds)
    return [BIN, "calibrate", "--live", f"vrpn+tcp://Tracker0@127.0.0.1:{port}",
            "--poses", str(poses), "--json", *extra]


def drain(fd, kept):
    """Reads a descriptor to its end, keeping the bytes (a terminal must be read, or the
    program blocks on a full buffer)."""
    while True:
        try:
            b = os.read(fd, 65536)
        except OSError:
            return
        if not b:
            return
        kept.append(b)


def redraws(kept):
    """How many times the view's header line (`<spinner> 12 s  3456 poses`) was drawn."""
    return len(re.findall(rb" \d+ s  \d+ poses", b"".join(kept)))


def finish(p):
    """Waits for a run; returns its CPU seconds (user + system, all threads)."""
    _, status, ru = os.wait4(p.pid, 0)
    code = os.waitstatus_to_exitcode(status)
    if code not in (0, 3):  # 3: the answer's quality is below a limit; still a full run
        raise SystemExit(f"calibrate exited {code}")
    return ru.ru_utime + ru.ru_stime


def plain(port, seconds, extra=()):
    out = []
    p = subprocess.Popen(command(port, seconds, list(extra)), stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE)
    t = threading.Thread(target=drain, args=(p.stderr.fileno(), out))
    t.start()
    cpu = finish(p)
    t.join()
    return cpu, sum(map(len, out)), len(b"".join(out).splitlines())


def report(port, seconds):
    page = os.path.join(os.environ.get("TMPDIR", "/tmp"), f"views-report-{os.getpid()}.html")
    try:
        return plain(port, seconds, ["--report", page])
    finally:
        if os.path.exists(page):
            os.remove(page)


def terminal(port, seconds):
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 80, 0, 0))
    out = []
    p = subprocess.Popen(command(port, seconds, []), stdout=subprocess.DEVNULL,
                         stderr=slave, env={**os.environ, "TERM": "xterm-256color"})
    os.close(slave)
    t = threading.Thread(target=drain, args=(master, out))
    t.start()
    cpu = finish(p)
    t.join()
    os.close(master)
    return cpu, sum(map(len, out)), redraws(out)


def browser(port, seconds):
    p = subprocess.Popen(command(port, seconds, ["--view", "127.0.0.1:0"]),
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    url = None
    fragments = [0]
    done = threading.Event()

    def poll():
        while not done.is_set():
            try:
                with urllib.request.urlopen(f"{url}live", timeout=5) as r:
                    body = r.read()
                fragments[0] += 1
                if body == b"done":
                    return
            except OSError:
                pass
            time.sleep(0.3)

    poller = None
    for line in p.stderr:
        m = re.search(r"live view at (http://\S+)", line)
        if m and poller is None:
            url = m.group(1).rstrip("/") + "/"
            poller = threading.Thread(target=poll)
            poller.start()
        if "now shows the report" in line:
            p.send_signal(signal.SIGINT)
    cpu = finish(p)
    done.set()
    if poller:
        poller.join()
    return cpu, 0, fragments[0]


RATE = 1000.0


def main():
    global RATE
    rate = float(sys.argv[1]) if len(sys.argv) > 1 else 1000.0
    RATE = rate
    seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 20.0
    runs = int(sys.argv[3]) if len(sys.argv) > 3 else 5
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "pivotcal", "--bin", "pivotcal",
                    "--example", "paced_vrpn"], cwd=ROOT, check=True)
    ways = {"plain": plain, "terminal": terminal, "report": report, "browser": browser}
    baseline = {"plain": "plain", "terminal": "plain", "report": "plain", "browser": "report"}
    cpu = {w: [] for w in ways}
    shown = {w: [] for w in ways}
    load0 = os.getloadavg()[0]
    for _ in range(runs):
        for name, way in ways.items():
            server, port = tracker(rate, seconds)
            c, bytes_out, fragments = way(port, seconds)
            server.kill()
            server.wait()
            cpu[name].append(c)
            shown[name].append((bytes_out, fragments))
    load1 = os.getloadavg()[0]
    print(f"{rate:.0f} Hz for {seconds:.0f} s a run, {runs} interleaved runs each, medians; "
          f"load average {load0:.2f} before, {load1:.2f} after")
    print(f"{'way':<9} {'CPU s':>7} {'min-max':>13} {'against':>8} {'added s':>8} "
          f"{'added %':>8} {'% of a core':>12}  shown")
    for name in ways:
        c = statistics.median(cpu[name])
        base = statistics.median(cpu[baseline[name]])
        added = c - base
        b = statistics.median(x[0] for x in shown[name]) / 1024
        k = statistics.median(x[1] for x in shown[name])
        what = {"plain": f"{b:.0f} KiB to stderr, {k:.0f} lines",
                "report": f"{b:.0f} KiB to stderr, {k:.0f} lines",
                "terminal": f"{b:.0f} KiB to stderr, {k / seconds:.1f} redraws a second",
                "browser": f"{k:.0f} fragments fetched ({k / seconds:.1f} a second)"}[name]
        spread = f"{min(cpu[name]):.3f}-{max(cpu[name]):.3f}"
        print(f"{name:<9} {c:7.3f} {spread:>13} {baseline[name]:>8} {added:8.3f} "
              f"{100 * added / base:7.1f}% "
              f"{100 * c / seconds:11.2f}%  {what}")


if __name__ == "__main__":
    main()

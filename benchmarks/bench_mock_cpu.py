"""CPU share of the mock fleet and the telemetry rate each vehicle keeps.

Runs ``python -m sitl_mock`` as a child process (N vehicles), listens on every vehicle's port
with raw UDP sockets (counting MAVLink 2 message ids from the header, no parsing cost), and
optionally streams velocity setpoints at 20 Hz to every vehicle like a live loop does.  Reports
the child's CPU time / wall time (from ``os.wait4`` rusage) and the per-vehicle
GLOBAL_POSITION_INT / LOCAL_POSITION_NED / ATTITUDE rates.

    python benchmarks/bench_mock_cpu.py --vehicles 7 --seconds 20 [--setpoints] [--base-port 20900]
"""

from __future__ import annotations

import argparse
import os
import selectors
import socket
import subprocess
import sys
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

IDS = {33: "GLOBAL_POSITION_INT", 32: "LOCAL_POSITION_NED", 30: "ATTITUDE"}


def cpu_s(pid: int) -> float | None:
    """utime + stime [s] of a running process (Linux /proc), None elsewhere."""
    try:
        fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", type=int, default=7)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--base-port", type=int, default=20900)
    ap.add_argument("--flavour", default="px4")
    ap.add_argument("--setpoints", action="store_true", help="stream 20 Hz velocity setpoints")
    args = ap.parse_args()
    n = args.vehicles
    socks = []
    sel = selectors.DefaultSelector()
    for i in range(n):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", args.base_port + i))
        s.setblocking(False)
        sel.register(s, selectors.EVENT_READ, i)
        socks.append(s)
    warm = 2.0
    child = subprocess.Popen(
        [sys.executable, "-m", "sitl_mock", "--vehicles", str(n), "--flavour", args.flavour,
         "--base-port", str(args.base_port), "--duration", str(args.seconds + warm),
         "--arm-delay", "0"], stdout=subprocess.DEVNULL)
    counts = [dict.fromkeys(IDS, 0) for _ in range(n)]
    peers: list = [None] * n
    mavs = [mavlink2.MAVLink(None, srcSystem=255, srcComponent=190) for _ in range(n)]
    t_start = time.monotonic()
    t0 = t_start + warm
    t_end = t0 + args.seconds
    next_sp = t_start
    cpu0 = None
    while time.monotonic() < t_end:
        if cpu0 is None and time.monotonic() >= t0:
            cpu0 = cpu_s(child.pid)
        for key, _ in sel.select(0.01):
            i = key.data
            while True:
                try:
                    data, addr = socks[i].recvfrom(4096)
                except BlockingIOError:
                    break
                peers[i] = addr
                if time.monotonic() >= t0 and len(data) > 10 and data[0] == 0xFD:
                    if data[5] != i + 1:
                        continue  # relayed peer positions: count each vehicle's own stream
                    mid = data[7] | (data[8] << 8) | (data[9] << 16)
                    if mid in counts[i]:
                        counts[i][mid] += 1
        now = time.monotonic()
        if args.setpoints and now >= next_sp:
            next_sp = now + 0.05
            for i, p in enumerate(peers):
                if p is not None:
                    m = mavs[i].set_position_target_local_ned_encode(
                        0, i + 1, 1, 1, 3527, 0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0, 0)
                    socks[i].sendto(m.pack(mavs[i]), p)
    cpu1 = cpu_s(child.pid)
    _, status, ru = os.wait4(child.pid, 0)
    wall = time.monotonic() - t_start
    cpu = ru.ru_utime + ru.ru_stime
    print(f"mock: {n} {args.flavour} vehicles, {wall:.1f} s wall (incl. {warm:.0f} s start-up), "
          f"CPU {cpu:.2f} s -> {100 * cpu / wall:.1f} % of one core"
          f"{' with 20 Hz setpoints to every vehicle' if args.setpoints else ''}")
    if cpu0 is not None and cpu1 is not None:
        print(f"steady state (after start-up): {cpu1 - cpu0:.2f} s CPU in {args.seconds:.0f} s "
              f"-> {100 * (cpu1 - cpu0) / args.seconds:.1f} % of one core")
    for i, c in enumerate(counts):
        rates = ", ".join(f"{IDS[k]} {v / args.seconds:.1f} Hz" for k, v in c.items())
        print(f"  sysid {i + 1}: {rates}")
    worst = min(v / args.seconds for c in counts for v in c.values())
    print(f"slowest stream: {worst:.1f} Hz (bar: >= 10 Hz)")
    for s in socks:
        s.close()
    sys.exit(0 if os.waitstatus_to_exitcode(status) == 0 else 1)


if __name__ == "__main__":
    main()

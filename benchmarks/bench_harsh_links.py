"""Benchmark: verified uploads and downloads over harsh links never report a false success.

    python benchmarks/bench_harsh_links.py [--runs 20] [--vehicles 5] [--items 31] [--loss 0.4]
                                           [--reorder 0.3] [--dup 0.1] [--hold-ms 30]
                                           [--retries 5] [--attempts 3] [--base-port 26400]

Each run: a fresh PX4-flavour MockFleet (PX4 keeps what it is sent, so the check below needs no
flavour rules) seeded with the run number; every vehicle's link gets ``--loss`` each way, and each
packet each way is duplicated with ``--dup`` and held back (reordered) with ``--reorder`` by up to
``--hold-ms``.  All vehicles are uploaded in parallel (``upload_fleet``: upload + verifying
read-back, QGC's timeouts, ``--retries`` resends per step, ``--attempts`` whole transfers), then
each is downloaded once more over the same harsh link.

A **false success** is the tool saying "verified" (or returning a download) while the vehicle's
store (read straight from the mock, not over the link) differs from what was sent (or returned).
A failure must be a one-line ``GcsPlannerError`` (exit code 5 or 6).  Prints per run the
outcomes and per phase the success rate, the median time of the successes and the false
successes.  Exit status 1 if any false success or unclear failure.  No assertion on timings.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

os.environ.setdefault("MAVLINK20", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gcs_planner.errors import GcsPlannerError  # noqa: E402
from mission_io.items import MissionItem, MissionType  # noqa: E402
from mission_io.mavconn import MavConn  # noqa: E402
from mission_io.transfer import Timeouts, download  # noqa: E402
from mission_io.verified import VehicleUpload, canonical_frame, upload_fleet  # noqa: E402
from sitl_mock.fleet import MockFleet  # noqa: E402

LAT0, LON0 = 473977418, 85455939


def mission(sysid: int, n: int, run: int) -> tuple[MissionItem, ...]:
    """``n`` distinct waypoints per vehicle and run (a stale list from another run cannot match)."""
    return tuple(MissionItem(seq=k, frame=3, command=16, x=LAT0 + 97 * k + 7 * run, y=LON0 + 300 * sysid - 13 * k,
                             z=20.0 + 0.5 * k, param1=float(run % 5), param2=2.0)
                 for k in range(n))


def key(it: MissionItem) -> tuple:
    """What a vehicle keeps of an item, flavour-neutrally: every field at MISSION_ITEM_INT's
    precision (params and z are float32 on the wire), the frame canonical (a download over
    MISSION_ITEM_INT reads GLOBAL_RELATIVE_ALT_INT, 6, for a stored GLOBAL_RELATIVE_ALT, 3: the same
    item), ``current`` left out."""
    f32 = [float(np.float32(v)) for v in (it.param1, it.param2, it.param3, it.param4, it.z)]
    frame = canonical_frame(it).frame
    return (it.seq, frame, it.command, it.autocontinue, it.x, it.y, it.mission_type, *f32)


def same(a, b) -> bool:
    return [key(x) for x in a] == [key(x) for x in b]


def clear_failure(exc: BaseException | None) -> bool:
    """A failure the user can read: a GcsPlannerError, one line, exit code 5 (link) or 6 (transfer)."""
    return (isinstance(exc, GcsPlannerError) and exc.exit_code in (5, 6)
            and "\n" not in str(exc) and str(exc).strip() != "")


@dataclass
class Tally:
    ok: int = 0
    failed: int = 0
    false_success: int = 0
    unclear: int = 0
    times_s: list[float] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def n(self) -> int:
        return self.ok + self.failed

    def line(self, name: str) -> str:
        med = f"{statistics.median(self.times_s):.1f} s" if self.times_s else "-"
        return (f"{name}: {self.ok}/{self.n} verified ({self.ok / max(self.n, 1):.0%}), median {med} per vehicle, "
                f"false successes {self.false_success}, unclear failures {self.unclear}")


def run_once(args: argparse.Namespace, run: int, up: Tally, down: Tally) -> str:
    """One fleet upload + download at the harsh link; adds to the tallies; returns a summary."""
    timeouts = Timeouts(retries=args.retries)
    with MockFleet(n_vehicles=args.vehicles, flavour="px4", base_port=args.base_port, seed=run) as fleet:
        links = [MavConn(fleet.url(s)).open() for s in fleet.sysids]
        try:
            for link in links:
                link.wait_autopilots(1, timeout_s=10.0)
            for s in fleet.sysids:
                fleet.vehicle(s).faults.set_link(loss=args.loss, dup=args.dup, reorder=args.reorder,
                                                 hold_s=args.hold_ms / 1000.0)
            sent = {s: mission(s, args.items, run) for s in fleet.sysids}
            jobs = [(link, VehicleUpload(sysid=s, mission=sent[s], flavour=12, upload_fence=False))
                    for link, s in zip(links, fleet.sysids)]
            results = upload_fleet(jobs, attempts=args.attempts, timeouts=timeouts)
            for r in results:
                held = fleet.vehicle(r.sysid).missions.items(0)
                if r.ok:
                    up.ok += 1
                    up.times_s.append(r.elapsed_s)
                    if not same(held, sent[r.sysid]):
                        up.false_success += 1
                        up.notes.append(f"run {run} sysid {r.sysid}: verified but the vehicle holds "
                                        f"{len(held)} items that differ from the {len(sent[r.sysid])} sent")
                else:
                    up.failed += 1
                    if not clear_failure(r.error):
                        up.unclear += 1
                        up.notes.append(f"run {run} sysid {r.sysid}: unclear failure {r.error!r}")
            def fetch(link: MavConn, s: int):
                t0 = time.monotonic()
                try:
                    return download(link, s, MissionType.MISSION, timeouts=timeouts), None, time.monotonic() - t0
                except Exception as exc:  # noqa: BLE001 - anything but a clear error is counted
                    return None, exc, time.monotonic() - t0

            with ThreadPoolExecutor(max_workers=len(links)) as pool:  # all vehicles at once, as upload_fleet
                fetched = list(pool.map(fetch, links, fleet.sysids))
            for s, (got, exc, dt) in zip(fleet.sysids, fetched):
                if got is None:
                    down.failed += 1
                    if not clear_failure(exc):
                        down.unclear += 1
                        down.notes.append(f"run {run} sysid {s}: unclear failure {exc!r}")
                    continue
                down.ok += 1
                down.times_s.append(dt)
                held = fleet.vehicle(s).missions.items(0)
                if not same(got, held):
                    down.false_success += 1
                    down.notes.append(f"run {run} sysid {s}: download returned {len(got)} items that differ "
                                      f"from the {len(held)} the vehicle holds")
            if fleet.loop_error is not None or fleet.errors:
                raise RuntimeError(f"mock failed: {fleet.loop_error or fleet.errors[0]!r}")
        finally:
            for link in links:
                link.close()
    return " ".join("v" if r.ok else "x" for r in results)


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--vehicles", type=int, default=5)
    ap.add_argument("--items", type=int, default=31)
    ap.add_argument("--loss", type=float, default=0.4, help="drop probability per packet, each way")
    ap.add_argument("--reorder", type=float, default=0.3, help="probability a packet is held back, each way")
    ap.add_argument("--dup", type=float, default=0.1, help="probability a packet is sent twice, each way")
    ap.add_argument("--hold-ms", type=float, default=30.0, help="longest hold of a reordered packet [ms]")
    ap.add_argument("--retries", type=int, default=5, help="resends per protocol step (QGC: 5)")
    ap.add_argument("--attempts", type=int, default=3, help="whole-transfer attempts")
    ap.add_argument("--base-port", type=int, default=26400)
    return ap


def bench(args: argparse.Namespace, *, echo=print) -> tuple[Tally, Tally]:
    up, down = Tally(), Tally()
    for run in range(args.runs):
        t0 = time.monotonic()
        summary = run_once(args, run, up, down)
        echo(f"run {run:2d}: upload {summary}  ({time.monotonic() - t0:.1f} s)")
    return up, down


def main() -> None:
    args = parser().parse_args()
    print(f"{args.vehicles} vehicles x {args.items} items, PX4 flavour, loss {args.loss:.0%} each way, "
          f"reorder {args.reorder:.0%} (hold <= {args.hold_ms:g} ms), duplicate {args.dup:.0%}, "
          f"retries {args.retries}, attempts {args.attempts}, {args.runs} runs")
    up, down = bench(args)
    print(up.line("upload + read-back"))
    print(down.line("download"))
    for note in (up.notes + down.notes)[:20]:
        print("  " + note)
    sys.exit(1 if up.false_success or down.false_success or up.unclear or down.unclear else 0)


if __name__ == "__main__":
    main()

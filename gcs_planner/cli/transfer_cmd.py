"""``gcs-planner upload`` / ``download``: the mission protocol from the command line.

``upload MISSIONS_DIR --connect URL [--connect URL2 ...] [--sysid N ...]`` reads ``fleet.json`` and
each vehicle's files, finds every vehicle by its heartbeat on one of the links (one link may carry
several system ids), uploads mission, fence and rally to all of them at once, reads each back and
compares with what that autopilot keeps of what it was sent (:mod:`mission_io.storage`), and
prints a per-vehicle table, then one ``warning:`` line per vehicle and kind of sent field the
vehicle does not keep (ArduCopter drops the waypoint radii and yaw, ...).  Exit 0 if every vehicle holds its mission, else the
worst error's code (6 transfer, 5 link).

Both take ``--signing-key FILE`` / ``--allow-unsigned`` (MAVLink 2 signing, docs/live.md "Signing").

``download --connect URL --sysid N -o FILE`` reads a vehicle's mission (+ fence + rally) into a
``.plan``, or into ``.waypoints`` (+ ``.fence.waypoints`` / ``.rally.waypoints``) by suffix.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

import typer

from gcs_planner.cli.common import (allow_unsigned_option, print_signing_counts, progress_enabled,
                                    signing_key_option, signing_options, user_errors)
from gcs_planner.errors import ConfigError, GcsPlannerError, LinkError, LinkTimeout


def _open_links(urls: list[str], signing=None):
    from mission_io.mavconn import MavConn

    if not urls:
        raise ConfigError("give at least one --connect URL (e.g. udpin://0.0.0.0:14550)", field="connect")
    links = []
    try:
        for u in urls:
            links.append(MavConn(u, signing=signing).open())
    except GcsPlannerError:
        for link in links:
            link.close()
        raise
    return links


def _discover(links, sysids: list[int], timeout_s: float) -> dict[int, object]:
    """sysid -> the link whose heartbeats carry it (waits up to ``timeout_s`` for all)."""
    deadline = time.monotonic() + timeout_s
    found: dict[int, object] = {}
    while True:
        for link in links:
            for sid in link.autopilots():
                found.setdefault(sid, link)
            for sid in sysids:  # a vehicle that signs when we have no key, or with another key
                problem = link.signing_problem(sid)
                if problem:
                    raise LinkError(problem)
        if all(s in found for s in sysids) or time.monotonic() >= deadline:
            return found
        time.sleep(0.05)


def _heard(links) -> str:
    parts = [f"{link.url}: {sorted(link.autopilots()) or 'none'}" for link in links]
    return "; ".join(parts)


def register(app: typer.Typer) -> None:
    """Add ``upload`` and ``download`` to ``app``."""

    @app.command("upload")
    def upload_cmd(
        missions: Path = typer.Argument(..., help="folder with fleet.json and the per-vehicle files (or the fleet.json)"),
        connect: list[str] = typer.Option([], "--connect", "-c",
                                          help="MAVLink link, e.g. udpin://0.0.0.0:14550 (repeatable)"),
        sysid: list[int] = typer.Option([], "--sysid", help="only these vehicles (repeatable; default all)"),
        no_fence: bool = typer.Option(False, "--no-fence", help="upload the mission only; leave fence and rally"),
        timeout: float = typer.Option(10.0, "--timeout", help="wait this long for the vehicles' heartbeats [s]"),
        attempts: int = typer.Option(3, "--attempts", help="whole-transfer attempts after loss-type failures"),
        retries: int = typer.Option(5, "--retries", help="resends per protocol step (QGC: 5)"),
        sequential: bool = typer.Option(False, "--sequential", help="one vehicle after the other"),
        signing_key: Optional[Path] = signing_key_option(),
        allow_unsigned: bool = allow_unsigned_option(),
    ) -> None:
        """Upload each vehicle's mission, fence and rally; verify by download; per-vehicle result."""
        with user_errors():
            signing = signing_options(signing_key, allow_unsigned)
            code = _upload(missions, connect, sysid, no_fence, timeout, attempts, retries, sequential, signing)
        if code:
            raise typer.Exit(code)

    @app.command("download")
    def download_cmd(
        connect: str = typer.Option(..., "--connect", "-c", help="MAVLink link, e.g. udpin://0.0.0.0:14550"),
        sysid: Optional[int] = typer.Option(None, "--sysid", help="vehicle system id (default: the only one heard)"),
        output: Path = typer.Option(..., "--output", "-o", help="FILE.plan or FILE.waypoints"),
        no_fence: bool = typer.Option(False, "--no-fence", help="mission only"),
        timeout: float = typer.Option(10.0, "--timeout", help="wait this long for the vehicle's heartbeat [s]"),
        attempts: int = typer.Option(3, "--attempts", help="whole-download attempts after loss-type failures"),
        retries: int = typer.Option(5, "--retries", help="resends per protocol step (QGC: 5)"),
        signing_key: Optional[Path] = signing_key_option(),
        allow_unsigned: bool = allow_unsigned_option(),
    ) -> None:
        """Read a vehicle's mission (+ fence + rally) back into a .plan or .waypoints file."""
        with user_errors():
            signing = signing_options(signing_key, allow_unsigned)
            _download(connect, sysid, output, no_fence, timeout, attempts, retries, signing)


# ------------------------------------------------------------------------------------------ upload
def _upload(missions: Path, connect: list[str], sysids: list[int], no_fence: bool, timeout_s: float,
            attempts: int, retries: int, sequential: bool, signing=None) -> int:
    from rich.console import Console
    from rich.table import Table

    from mission_io.fleet import load_fleet_missions
    from mission_io.transfer import Timeouts
    from mission_io.verified import VehicleResult, VehicleUpload, upload_fleet

    if attempts < 1 or retries < 0 or timeout_s <= 0:
        raise ConfigError("--attempts >= 1, --retries >= 0 and --timeout > 0 please", field="attempts")
    _manifest, vms = load_fleet_missions(missions)
    by_sysid = {vm.sysid: vm for vm in vms}
    for s in sysids:
        if s not in by_sysid:
            raise ConfigError(f"no vehicle with sysid {s} in {missions} (have {sorted(by_sysid)})", field="sysid")
    chosen = [by_sysid[s] for s in (sysids or sorted(by_sysid))]
    timeouts = Timeouts(retries=retries, heartbeat_s=max(timeout_s, 0.1))
    links = _open_links(connect, signing)
    import sys

    out = Console() if sys.stdout.isatty() else Console(width=160)
    try:
        where = _discover(links, [vm.sysid for vm in chosen], timeout_s)
        results: dict[int, VehicleResult] = {}
        jobs = []
        for vm in chosen:
            if vm.sysid in where:
                jobs.append((where[vm.sysid], VehicleUpload.from_mission(vm, upload_fence=not no_fence)))
            else:
                err = LinkTimeout(f"vehicle sysid {vm.sysid}: no heartbeat within {timeout_s:.1f} s on any link "
                                  f"(heard: {_heard(links)})")
                results[vm.sysid] = VehicleResult(sysid=vm.sysid, ok=False, detail=str(err), error=err,
                                                  exit_code=err.exit_code)
        for r in _run_with_progress(jobs, attempts, timeouts, sequential, upload_fleet):
            results[r.sysid] = r
    finally:
        for link in links:
            link.close()
        print_signing_counts(links)

    table = Table(title=f"upload {missions}")
    for col in ("sysid", "vehicle", "link", "result", "detail", "time [s]"):
        table.add_column(col)
    link_of = {job.sysid: str(link.url) for link, job in jobs}
    for vm in chosen:
        r = results[vm.sysid]
        table.add_row(str(vm.sysid), vm.name, link_of.get(vm.sysid, "-"), "ok" if r.ok else "FAILED", r.detail,
                      f"{r.elapsed_s:.1f}")
    out.print(table)
    for vm in chosen:  # what each vehicle does not keep of what it was sent (mission_io.storage)
        for w in results[vm.sysid].warnings:
            out.print(f"warning: sysid {vm.sysid} {vm.name}: {w}", soft_wrap=True, highlight=False, markup=False)
    failed = [results[vm.sysid] for vm in chosen if not results[vm.sysid].ok]
    if failed:
        typer.echo(f"error: {len(failed)} of {len(chosen)} vehicle(s) failed: "
                   + "; ".join(r.detail for r in failed), err=True)
        return max(r.exit_code for r in failed)
    return 0


def _run_with_progress(jobs, attempts, timeouts, sequential, upload_fleet):
    if not jobs:
        return []
    if not progress_enabled():
        return upload_fleet(jobs, attempts=attempts, timeouts=timeouts, parallel=not sequential)
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  transient=False, console=Console(stderr=True)) as prog:
        # one bar per vehicle over mission, fence and rally: each item counts once uploaded, once read back
        base: dict[tuple[int, str], int] = {}
        totals: dict[int, int] = {}
        for _l, job in jobs:
            parts = [("mission", job.mission)] + ([("fence", job.fence), ("rally", job.rally)] if job.upload_fence else [])
            acc = 0
            for label, its in parts:
                base[(job.sysid, label)] = acc
                acc += 2 * len(its)
            totals[job.sysid] = max(acc, 1)
        tasks = {job.sysid: prog.add_task(f"sysid {job.sysid} {job.name}", total=totals[job.sysid]) for _l, job in jobs}

        def cb(sid: int, label: str, done: int, _total: int) -> None:
            prog.update(tasks[sid], description=f"sysid {sid} {label}", completed=base[(sid, label)] + done)

        results = upload_fleet(jobs, attempts=attempts, timeouts=timeouts, parallel=not sequential, progress=cb)
        for r in results:
            prog.update(tasks[r.sysid], description=f"sysid {r.sysid} {'verified' if r.ok else 'FAILED'}",
                        **({"completed": totals[r.sysid]} if r.ok else {}))
        return results


# ------------------------------------------------------------------------------------------ download
def _download(connect: str, sysid: int | None, output: Path, no_fence: bool, timeout_s: float, attempts: int,
              retries: int, signing=None) -> None:
    from gcs_planner.plan_file import atomic_write_text
    from mission_io.items import Autopilot, MissionType
    from mission_io.mission import HomePosition, VehicleMission, has_home_item, renumber
    from mission_io.plan_json import write_plan_file
    from mission_io.transfer import Timeouts, download, request_home, require_capability
    from mission_io.verified import canonical_frame
    from mission_io.wpl import items_to_wpl, mission_to_wpl
    from gcs_planner.errors import MissionTransferError

    suffix = output.suffix.lower()
    if suffix not in (".plan", ".waypoints"):
        raise ConfigError(f"{output}: say .plan or .waypoints", field="output")
    if attempts < 1 or retries < 0 or timeout_s <= 0:
        raise ConfigError("--attempts >= 1, --retries >= 0 and --timeout > 0 please", field="attempts")
    timeouts = Timeouts(retries=retries, heartbeat_s=timeout_s)
    (link,) = _open_links([connect], signing)
    try:
        info = link.wait_autopilot(sysid, timeout_s=timeout_s)
        if sysid is None:
            time.sleep(1.2)  # heartbeats come at 1 Hz: give every vehicle on the link one chance
        if sysid is None and len(link.autopilots()) > 1:
            raise ConfigError(f"{connect} carries several vehicles {sorted(link.autopilots())}: pick one with --sysid",
                              field="sysid")
        sid = info.sysid

        def fetch(mt: MissionType) -> list:
            for attempt in range(1, attempts + 1):
                try:
                    return [canonical_frame(it) for it in download(link, sid, mt, compid=info.compid,
                                                                     timeouts=timeouts)]
                except MissionTransferError as exc:
                    if not getattr(exc, "retryable", False) or attempt == attempts:
                        raise
            raise AssertionError("unreachable")  # pragma: no cover

        items = fetch(MissionType.MISSION)
        extra: dict[MissionType, list] = {MissionType.FENCE: [], MissionType.RALLY: []}
        if not no_fence:
            for mt in extra:
                try:
                    require_capability(link, sid, mt, compid=info.compid, timeouts=timeouts)
                except MissionTransferError as exc:
                    typer.echo(f"note: {exc}; no {mt.label} read", err=True)
                    continue
                extra[mt] = fetch(mt)
        flavour = {3: Autopilot.ARDUPILOTMEGA, 12: Autopilot.PX4}.get(info.autopilot, Autopilot.GENERIC)
        if has_home_item(flavour) and items:
            h = items[0]
            home = HomePosition(lat_deg=h.lat_deg, lon_deg=h.lon_deg, alt_amsl_m=h.z)
        else:
            got = request_home(link, sid, compid=info.compid, timeouts=timeouts)
            if got is None:
                pos = next((it for it in items if it.x or it.y), None)
                if pos is None:
                    got = (0.0, 0.0, 0.0)
                else:
                    got = (pos.lat_deg, pos.lon_deg, 0.0)
                typer.echo("note: the vehicle did not report HOME_POSITION; home taken from the first "
                           "positional item at 0 m AMSL", err=True)
            home = HomePosition(lat_deg=got[0], lon_deg=got[1], alt_amsl_m=got[2])
    finally:
        link.close()
        print_signing_counts([link])

    vm = VehicleMission(sysid=sid, flavour=flavour, home=home, items=renumber(items, MissionType.MISSION),
                        fence_items=renumber(extra[MissionType.FENCE], MissionType.FENCE),
                        rally_items=renumber(extra[MissionType.RALLY], MissionType.RALLY),
                        name=output.name.split(".")[0])
    written = [output]
    if suffix == ".plan":
        write_plan_file(vm, output)
    else:
        atomic_write_text(output, mission_to_wpl(vm))
        stem = output.with_suffix("")
        for kind, its in (("fence", vm.fence_items), ("rally", vm.rally_items)):
            if its:
                p = stem.with_name(f"{stem.name}.{kind}.waypoints")
                atomic_write_text(p, items_to_wpl(its))
                written.append(p)
    typer.echo(f"sysid {sid}: mission {len(vm.items)}, fence {len(vm.fence_items)}, rally {len(vm.rally_items)} "
               f"items -> {', '.join(str(p) for p in written)}")

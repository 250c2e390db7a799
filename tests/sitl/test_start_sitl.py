"""``gcs-planner start`` on real autopilots: the README's export of ``copter-3uav-v --seed 1`` flown in
AUTO / MISSION by 3 ArduCopter and 3 PX4 at once (each fleet its own links), with and without
``--keep-time``, from the plan's start slots (the rigs' homes, tests/sitl/rigs.py).

Asserted: exit 0; every vehicle reaches its last node; the missions start within 1 s of each other;
the separation guard keeps every pair beyond the plan's safety distance (issue 20, finding 7);
the flight record is written where the README's flow expects it (next to the export folder,
finding 6).  Measured and printed (docs/live.md): the start spread, the lag at each node, the
least separation, the separation holds.  The vehicles end 370 m from home: the next test that needs
them on their start slots restarts the rigs.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.sitl
FLIGHT_TIMEOUT_S = 600


def _fleets(sitl_fleet) -> dict:
    out = {}
    for flavour in ("ardupilot", "px4"):
        try:
            out[flavour] = sitl_fleet(flavour, at_home=True)  # on the plan's start slots
        except pytest.skip.Exception:
            continue
    if not out:
        pytest.skip("no autopilot available")
    return out


def _parse(stdout: str) -> dict:
    spread = re.search(r"missions started within ([0-9.]+) s", stdout)
    rows = {}
    for m in re.finditer(r"^sysid (\d+): (\w+), last node (reached|NOT reached), lag at nodes \[s\] \{([^}]*)\}, "
                         r"min separation fleet ([0-9.inf]+) m.*$", stdout, re.M):
        lags = [float(x.split(":")[1]) for x in m.group(4).split(",") if ":" in x]
        holds = re.search(r"separation holds (\d+) \(([0-9.]+) s\)", m.group(0))
        rows[int(m.group(1))] = {"phase": m.group(2), "reached": m.group(3) == "reached", "node_lags_s": lags,
                                 "min_sep_m": float(m.group(5)),
                                 "holds": int(holds.group(1)) if holds else 0,
                                 "hold_s": float(holds.group(2)) if holds else 0.0}
    return {"spread_s": float(spread.group(1)) if spread else None, "vehicles": rows}


@pytest.mark.timeout(FLIGHT_TIMEOUT_S + 300)
@pytest.mark.parametrize("keep_time", [False, True], ids=["plain", "keep-time"])
def test_start_flies_the_readme_export(keep_time, sitl_fleet, readme_flow, tmp_path):
    fleets = _fleets(sitl_fleet)
    procs, t0 = {}, time.monotonic()
    for flavour, fleet in fleets.items():
        folder = readme_flow.export(flavour, "land")
        cmd = [sys.executable, "-m", "gcs_planner", "start", folder, "--upload", "--quiet", "--connect-timeout", "60",
               "--timeout", "400"] + (["--keep-time"] if keep_time else [])
        if flavour == "px4":  # the ArduCopter flight keeps the default place (flights/ next to the exports)
            cmd += ["--record", f"flights-px4-{'kt' if keep_time else 'plain'}"]
        for u in fleet.urls:
            cmd += ["--connect", u]
        procs[flavour] = subprocess.Popen(cmd, cwd=readme_flow.root, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                          text=True)
    results, problems = {}, []
    for flavour, p in procs.items():
        try:
            out, err = p.communicate(timeout=FLIGHT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            p.kill()
            out, err = p.communicate()
            problems.append(f"{flavour}: start did not end within {FLIGHT_TIMEOUT_S} s")
        res = _parse(out)
        res.update(exit=p.returncode, wall_s=round(time.monotonic() - t0, 1),
                   record=re.search(r"flight record: (\S+)", err).group(1) if "flight record:" in err else None)
        results[flavour] = res
        print(f"\n--- start {flavour} ({'--keep-time' if keep_time else 'no --keep-time'}):\n{out}\n{err}")
    (tmp_path / "measured.json").write_text(json.dumps(results, indent=1))
    print("measured:", json.dumps(results))
    assert not problems, problems
    for flavour, res in results.items():
        assert res["exit"] == 0, (flavour, res)
        vs = res["vehicles"]
        assert sorted(vs) == [1, 2, 3] and all(v["reached"] for v in vs.values()), (flavour, res)
        assert res["spread_s"] is not None and res["spread_s"] < 1.0, (flavour, res)
        assert min(v["min_sep_m"] for v in vs.values()) > 5.0, (flavour, res)  # the plan's safety distance
        assert res["record"], (flavour, res)
        assert (readme_flow.root / res["record"] / "summary.json").is_file(), res["record"]
    if "ardupilot" in results:  # the README's flow: flights/ next to the export folder
        assert (readme_flow.root / results["ardupilot"]["record"]).parent == readme_flow.root / "flights"

"""Record the real autopilots' facts: every conformance probe on vehicle 1 of each rig.

    python -m tests.conformance.record /work/shared/sitl                 # start the rigs, all probes
    python -m tests.conformance.record /work/shared/sitl --only storage.items --flavour ardupilot
    python -m tests.conformance.record --urls --print                    # SITL named by GCS_SITL_*
    python -m tests.conformance.record --mock [--only PROBE]             # the mock against the facts

Writes (merges: only the probes and flavours run are replaced) ``tests/conformance/real_facts.json``
unless ``--print`` (observations to stdout only).  The rigs are reset after each probe (restarted
after a ``dirty`` one) and stopped at the end.  Run it in your own network namespace when others
share the machine (the rigs' ports are fixed).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import sys
import time

from tests.conformance.framework import FACTS_PATH, all_probes, load_facts, real_target, save_facts
from tests.sitl.rigs import FLAVOURS, URL_ENV, Rigs, RigError, install_signal_stop


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.conformance.record", description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", nargs="?", help="the rigs' folder (../shared/sitl); omit with --urls")
    ap.add_argument("--urls", action="store_true", help="use the SITL named by GCS_SITL_ARDUPILOT / GCS_SITL_PX4")
    ap.add_argument("--only", action="append", help="probe name (repeatable; a prefix ending in '.' takes a group)")
    ap.add_argument("--flavour", action="append", choices=FLAVOURS)
    ap.add_argument("--print", dest="print_only", action="store_true", help="print, do not write the facts file")
    ap.add_argument("--mock", action="store_true", help="run the probes on the mock and show every difference "
                                                        "from the recorded facts (writes nothing)")
    args = ap.parse_args(argv)
    if not args.folder and not args.urls and not args.mock:
        ap.error("give the rigs' folder, --urls or --mock")
    probes = all_probes()
    chosen = [p for n, p in probes.items()
              if not args.only or any(n == o or (o.endswith(".") and n.startswith(o)) for o in args.only)]
    if not chosen:
        ap.error(f"no probe matches {args.only} (have {', '.join(probes)})")
    if args.mock:
        return _mock(chosen, args.flavour or FLAVOURS)
    rigs = Rigs(args.folder, only=tuple(args.flavour or FLAVOURS)) if args.folder else None
    if rigs is not None:
        install_signal_stop(rigs)
    facts = load_facts()
    failures = 0
    try:
        for flavour in args.flavour or FLAVOURS:
            todo = [p for p in chosen if flavour in p.flavours]
            if not todo:
                continue
            try:
                rig = rigs.rig(flavour) if rigs is not None else None
            except RigError as exc:
                print(f"error: {exc}", file=sys.stderr)
                failures += 1
                continue
            import os

            urls = rig.urls() if rig is not None else [u for u in os.environ.get(URL_ENV[flavour], "").split(",") if u]
            if not urls:
                print(f"skip {flavour}: {URL_ENV[flavour]} not set", file=sys.stderr)
                continue
            for p in todo:
                t0 = time.monotonic()
                if rig is not None and p.needs_home:
                    rig.at_home()
                target = real_target(flavour, urls, rig.homes[0] if rig is not None else None, rig)
                try:
                    obs = p.run(target)
                except Exception as exc:  # noqa: BLE001 - reported, the others go on
                    print(f"FAILED {p.name} [{flavour}]: {exc!r}", file=sys.stderr)
                    failures += 1
                    obs = None
                finally:
                    if rig is not None:
                        rig.restart() if p.dirty else rig.reset()
                if obs is None:
                    continue
                print(f"{p.name} [{flavour}] ({time.monotonic() - t0:.1f} s): {json.dumps(obs)}", flush=True)
                if p.check_real is not None:
                    try:
                        p.check_real(obs, flavour)
                    except AssertionError as exc:
                        print(f"note: {p.name} [{flavour}]: must-hold fails on the real autopilot: {exc}", file=sys.stderr)
                facts.setdefault("probes", {}).setdefault(p.name, {})[flavour] = obs
        if not args.print_only:
            facts["recorded"] = {"at": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
                                 "command": "python -m tests.conformance.record " + " ".join(argv or sys.argv[1:]),
                                 "rigs": "ArduCopter 90700977 (2025-07-21), PX4 v1.16.0 SIH (shared/sitl/README.md)"}
            save_facts(facts)
            print(f"wrote {FACTS_PATH}")
    finally:
        if rigs is not None:
            rigs.stop_all()
    return 1 if failures else 0


def _mock(chosen, flavours) -> int:
    """Every chosen probe on the mock, with the real facts beside it, key by key."""
    from tests.conformance.framework import assert_same, mock_target
    from tests.sitl.rigs import plan_homes

    facts, bad = load_facts().get("probes", {}), 0
    for flavour in flavours:
        for p in chosen:
            if flavour not in p.flavours:
                continue
            with mock_target(flavour, plan_homes(1)[0], **p.mock_fleet) as t:
                obs = p.run(t)
            real = facts.get(p.name, {}).get(flavour)
            try:
                (p.compare or (lambda m, r, _f: assert_same(m, r)))(obs, real, flavour)
                verdict = "same"
            except AssertionError as exc:
                verdict, bad = f"DIFFERS: {exc}", bad + 1
            print(f"{p.name} [{flavour}]: {verdict}")
            for k in sorted(set(obs) | set(real or {})):
                m, r = obs.get(k), (real or {}).get(k)
                if m != r:
                    print(f"   {k}: mock {json.dumps(m)}\n   {' ' * len(k)}  real {json.dumps(r)}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

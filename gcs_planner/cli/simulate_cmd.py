"""``gcs-planner simulate``: fly a plan in closed loop with DWA against moving obstacles.

Parses, calls :mod:`gcs_planner.dwa.simulate`, renders; no logic of its own beyond aggregation.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any, Optional

import typer

from gcs_planner.cli.common import user_errors
from gcs_planner.errors import EXIT_RESULT_UNACCEPTABLE, ConfigError

SIM_FORMAT = "gcs-planner/sim"
SIM_VERSION = 1


def _render(title: str, rows: list[tuple[str, str]]) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title, show_header=True)
    table.add_column("metric")
    table.add_column("value", justify="right")
    for k, v in rows:
        table.add_row(k, v)
    Console().print(table)


def _fmt(v: Any, unit: str = "") -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.2f}{unit}" if math.isfinite(v) else "inf"
    return f"{v}{unit}"


def _tracks(res: Any, every_s: float = 1.0) -> dict[str, Any]:
    """Flown tracks and obstacle tracks, down-sampled to ``every_s`` (for plotting elsewhere)."""
    dt = res.metrics["dt_s"] or 1.0
    stride = max(1, int(round(every_s / dt)))
    idx = list(range(0, len(res.times_s), stride))
    if idx[-1] != len(res.times_s) - 1:
        idx.append(len(res.times_s) - 1)
    return {
        "times_s": res.times_s[idx],
        "vehicles_m": res.pos_m[:, idx],
        "obstacles_m": res.obstacle_pos_m[idx].transpose(1, 0, 2),
        "obstacle_ids": list(res.obstacle_ids),
    }


def simulate_command(
    result: Path = typer.Argument(..., help="result JSON written by `gcs-planner plan`"),
    traffic: Optional[Path] = typer.Option(None, "--traffic", help="moving obstacles (traffic TOML)"),
    encounters: int = typer.Option(0, "--encounters", min=0, help="run N seeded random crossing encounters"),
    seed: int = typer.Option(0, "--seed", help="seed for --encounters"),
    together: bool = typer.Option(False, "--together",
                                  help="fly all --encounters obstacles in one run (the paper's Figure 13 setting)"),
    out: Path = typer.Option(Path("out"), "--out", help="output folder for sim.json and sim.png"),
    static: bool = typer.Option(False, "--static", help="give DWA the obstacles with zero velocity (comparison)"),
    t_max: Optional[float] = typer.Option(None, "--t-max", help="stop time in seconds (default 2 x planned arrival + 10)"),
    plot: bool = typer.Option(True, "--plot/--no-plot", help="write sim.png"),
    strict: bool = typer.Option(False, "--strict", help="exit 8 on any collision or no-fly-zone entry"),
    zone_events: Optional[Path] = typer.Option(None, "--zone-events",
                                               help="zones appearing at plan times ([[event]] t_s, [[event.nfz]]): "
                                                    "replanned in flight as `fly` does"),
) -> None:
    """Fly the plan in a closed-loop simulation: each vehicle driven by the DWA local planner around
    its planned path, against moving obstacles (--traffic file, or --encounters N random crossers).
    Writes sim.json (metrics) and sim.png (planned dashed, flown solid, obstacle tracks)."""
    with user_errors():
        from gcs_planner.dwa import DwaConfig
        from gcs_planner.plan_file import atomic_write_text, json_ready, read_plan
        from gcs_planner.dwa.simulate import crossing_encounters, simulate, summarize
        from gcs_planner.dwa.traffic import Traffic, load_traffic

        if traffic is not None and encounters:
            raise ConfigError("give --traffic or --encounters, not both", field="--traffic")
        if t_max is not None and not t_max > 0:
            raise ConfigError("must be > 0", field="--t-max")
        plan = read_plan(result)
        cfg = DwaConfig.from_plan(plan)
        events: tuple = ()
        if zone_events is not None:
            from gcs_planner.scenario.zones import load_zone_events, zone_top_default

            events = load_zone_events(zone_events, height_default_m=zone_top_default(plan))
        if together and not encounters:
            raise ConfigError("needs --encounters N", field="--together")
        if encounters:
            scenes = crossing_encounters(plan, encounters, seed=seed)
            source: Any = {"encounters": encounters, "seed": seed, "together": together}
            if together:
                scenes = [Traffic(obstacles=tuple(o for tr in scenes for o in tr.obstacles), origin=plan.origin,
                                  source=f"<{encounters} encounters together>")]
        else:
            scenes = [load_traffic(traffic, origin=plan.origin) if traffic is not None else Traffic()]
            source = str(traffic) if traffic is not None else None
        runs = []
        results = []
        for tr in scenes:
            res = simulate(plan, tr, cfg=cfg, t_max_s=t_max, static_obstacles=static, zone_events=events)
            runs.append(res.metrics)
            results.append(res)
        doc: dict[str, Any] = {
            "format": SIM_FORMAT, "version": SIM_VERSION, "plan": str(result), "scenario": plan.scenario_name,
            "traffic": source, "static_obstacles": static, "dwa": dataclasses.asdict(cfg),
            "zone_events": str(zone_events) if zone_events is not None else None,
        }
        multi = bool(encounters) and not together
        if multi:
            doc["summary"] = summarize(runs)
            doc["runs"] = runs
            worst = min(range(len(runs)), key=lambda j: (runs[j]["min_obstacle_clearance_m"]
                                                          if runs[j]["min_obstacle_clearance_m"] is not None
                                                          else math.inf))
        else:
            doc["metrics"] = runs[0]
            doc["tracks"] = _tracks(results[0])
            worst = 0
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "sim.json", json.dumps(json_ready(doc), indent=1, allow_nan=False) + "\n")
        if plot:
            from gcs_planner.figures.sim import draw_simulation

            label = (f"encounter {worst} of {encounters} (closest)" if multi else
                     f"{encounters} crossing obstacles (seed {seed})" if encounters else
                     (traffic.name if traffic else "no traffic"))
            draw_simulation(results[worst], out / "sim.png",
                            nfz=plan.nfz + plan.polygons + tuple(z for e in events for z in e.zones),
                            title=f"{plan.scenario_name}: {label}" + (" [static obstacles]" if static else ""))
        if multi:
            s = doc["summary"]
            rows = [("encounters", _fmt(s["n_runs"])), ("runs with a collision", _fmt(s["runs_with_collision"])),
                    ("collisions (obstacle / vehicle)", f"{s['collisions_obstacle']} / {s['collisions_vehicle']}"),
                    ("separation violations", _fmt(s["separation_violations"])),
                    ("no-fly-zone entries", _fmt(s["nfz_entries"])), ("vehicles not arrived", _fmt(s["not_arrived"])),
                    ("min obstacle clearance", _fmt(s["min_obstacle_clearance_m"], " m")),
                    ("min vehicle separation", _fmt(s["min_vehicle_separation_m"], " m")),
                    ("max cross-track", _fmt(s["max_cross_track_m"], " m")),
                    ("arrival delay mean / median / max",
                     " / ".join(_fmt(s["arrival_delay_s"][k], " s") for k in ("mean", "median", "max")))]
            bad = s["collisions_obstacle"] + s["collisions_vehicle"] + s["nfz_entries"]
        else:
            m = runs[0]
            rows = [("vehicles arrived", f"{m['n_arrived']} / {m['n_vehicles']}"),
                    ("obstacles", _fmt(m["n_obstacles"])),
                    ("collisions (obstacle / vehicle)", f"{m['collisions_obstacle']} / {m['collisions_vehicle']}"),
                    ("separation violations", _fmt(m["separation_violations"])),
                    ("no-fly-zone entries", _fmt(m["nfz_entries"])),
                    ("min obstacle clearance", _fmt(m["min_obstacle_clearance_m"], " m")),
                    ("min vehicle separation", _fmt(m["min_vehicle_separation_m"], " m")),
                    ("cross-track max / mean", f"{_fmt(m['max_cross_track_m'], ' m')} / {_fmt(m['mean_cross_track_m'], ' m')}"),
                    ("sync error max / mean", f"{_fmt(m['max_sync_error_m'], ' m')} / {_fmt(m['mean_sync_error_m'], ' m')}"),
                    ("planned arrival", _fmt(m["planned_arrival_s"], " s")),
                    ("arrival delay per vehicle", ", ".join(_fmt(d, " s") for d in m["arrival_delay_s"])),
                    ("DWA modes", ", ".join(f"{k} {v}" for k, v in m["modes"].items()))]
            for r in m.get("replans", []):
                rows.append((f"replan {r['n']} at {_fmt(r['t_start_s'], ' s')}",
                             f"error: {r['error']}" if r.get("error") else
                             f"{_fmt(r['runtime_s'], ' s')}, fitness {_fmt(r['fitness'])}, "
                             f"{'feasible' if r['feasible'] else 'INFEASIBLE'}, switched at {_fmt(r['t_switch_s'], ' s')}"))
            bad = m["collisions_obstacle"] + m["collisions_vehicle"] + m["nfz_entries"]
        _render(f"simulate {plan.scenario_name}", rows)
        typer.echo(f"wrote {out / 'sim.json'}" + (f" and {out / 'sim.png'}" if plot else ""))
    if strict and bad:
        raise typer.Exit(EXIT_RESULT_UNACCEPTABLE)


def register(app: typer.Typer) -> None:
    """Add ``simulate`` to ``app``."""
    app.command("simulate")(simulate_command)

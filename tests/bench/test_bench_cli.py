"""``gcs-planner bench`` through typer's CliRunner, with the real planner at a tiny budget."""

from __future__ import annotations

from typer.testing import CliRunner

from gcs_planner.bench.runner import load_rows
from gcs_planner.cli.app import app

runner = CliRunner()


def test_bench_runs_resumes_and_reports(tmp_path):
    out = tmp_path / "bench"
    doc = tmp_path / "results.md"
    doc.write_text("intro\n<!-- BEGIN GENERATED:uav-count.plain -->\n<!-- END GENERATED:uav-count.plain -->\n")
    args = ["bench", "-e", "uav-count", "--runs", "2", "--workers", "1", "-a", "ni-gwo,gwo",
            "--budget-scale", "0.05", "--out", str(out), "--results-md", str(doc)]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "12 asked, 0 already" in res.output
    rows = load_rows(out / "runs.csv")
    assert len(rows) == 12 and {(r["n_agents"], r["n_iter"]) for r in rows} == {(12, 3)}
    report = (out / "report.md").read_text()
    assert "| | | GWO | NI-GWO |" in report and "The paper's Table 2, as printed" in report
    assert "| 7 UAVs | Average path length (cells) |" in doc.read_text()
    figs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert figs == ["fig09-convergence-uav-count-plain.png", "fig14-algorithms-plain.png"]
    assert all((out / "figures" / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for f in figs)

    res = runner.invoke(app, args + ["--no-figures"])
    assert res.exit_code == 0, res.output
    assert "12 asked, 12 already" in res.output and "0 run now" in res.output
    assert len(load_rows(out / "runs.csv")) == 12


def test_bench_errors_are_one_line(tmp_path):
    res = runner.invoke(app, ["bench", "--mode", "fast", "--out", str(tmp_path)])
    assert res.exit_code == 3 and "--mode must be plain, staged or both" in res.output
    res = runner.invoke(app, ["bench", "-e", "table9", "--out", str(tmp_path)])
    assert res.exit_code == 3 and "unknown experiment 'table9'" in res.output
    (tmp_path / "runs.csv").write_text("experiment,oops\n")
    res = runner.invoke(app, ["bench", "-e", "uav-count", "--runs", "1", "--out", str(tmp_path)])
    assert res.exit_code == 4 and "runs.csv line 1: header" in res.output
    assert "Traceback" not in res.output


def test_bench_refuses_a_folder_of_other_code(tmp_path):
    def args(runs):
        return ["bench", "-e", "uav-count", "--runs", str(runs), "--workers", "1", "-a", "gwo",
                "--budget-scale", "0.05", "--no-figures", "--out", str(tmp_path)]

    res = runner.invoke(app, args(1))
    assert res.exit_code == 0, res.output
    (tmp_path / "code.json").write_text('{"code": "feedfacefeedface"}\n')
    res = runner.invoke(app, args(2))
    assert res.exit_code == 4 and "holds runs of other planning code (code feedfacefeedface" in res.output
    assert "Traceback" not in res.output
    res = runner.invoke(app, args(2) + ["--mixed-code"])
    assert res.exit_code == 0, res.output
    assert "3 asked, 3 already" not in res.output and "6 asked, 3 already" in res.output

"""ducct-report's console (issue 31 §4): it reports progress through its stages and, for
one run, prints a short summary that points at run.md instead of printing run.md whole."""

from __future__ import annotations

import numpy as np
from report_fakes import episode, fake_steps, make_run

from sim.harness.report.build import build_report
from sim.harness.report.cli import main
from sim.harness.report.run import run_report


def test_build_report_names_each_stage_it_enters(tmp_path):
    rng = np.random.default_rng(4)
    for n in range(2):
        make_run(tmp_path / "s", n, "ducct", "c3p3", n, ep=episode(), steps=fake_steps(rng, 60))
    seen: list[str] = []
    build_report([tmp_path / "s"], tmp_path / "out", progress=seen.append)
    assert seen[0] == "reading run folders"
    for stage in ("tables", "boxplots", "NEES", "calibration"):
        assert stage in seen, seen
    assert seen.index("tables") < seen.index("calibration")


def test_one_run_prints_a_short_summary_pointing_at_run_md(tmp_path, capsys):
    rng = np.random.default_rng(5)
    run = make_run(tmp_path / "m", 0, "ducct", "c3p3", 0, ep=episode(td=41.5), steps=fake_steps(rng, 60))
    seen: list[str] = []
    run_report(run, tmp_path / "probe", make_figures=False, progress=seen.append)
    assert seen and seen[0] == "reading the run"
    assert main([str(run), "--out", str(tmp_path / "out"), "--no-figures"]) == 0
    out = capsys.readouterr().out.splitlines()
    md = (tmp_path / "out" / "run.md").read_text()
    assert len(out) < 12 and len(out) < len(md.splitlines())  # a summary, not run.md
    assert any("41.5" in line for line in out), out
    assert f"  everything: {tmp_path / 'out' / 'run.md'} (or ducct-report RUN -v)" in out
    assert out[-1].startswith(f"report: {tmp_path / 'out'} (") and out[-1].endswith(" files)")
    assert main([str(run), "--out", str(tmp_path / "out_v"), "--no-figures", "-v"]) == 0
    assert (tmp_path / "out_v" / "run.md").read_text() in capsys.readouterr().out  # -v: all of it

"""Finding run folders and reading them: nesting, corrupt files, labels and fallbacks."""

from __future__ import annotations

import json

import numpy as np
import yaml
from report_fakes import episode, make_run

from sim.harness.report.collect import collect_runs, find_run_dirs, infer_loc_setup, infer_pred_setup, read_run


def test_find_nested_sorted_and_skips_report(tmp_path):
    root = tmp_path / "sweep"
    for n in (10, 2, 0):
        make_run(root, n, ep=episode())
    make_run(root / "deeper" / "again", 1, ep=episode())
    make_run(root / "report", 3, ep=episode())  # a report folder is never a run
    (root / "multirun.yaml").write_text("x: 1\n")
    found = [p.relative_to(root.resolve()).as_posix() for p in find_run_dirs([root])]
    assert found == ["0", "2", "10", "deeper/again/1"]
    # a single run folder given directly, and the same sweep twice, count once
    assert len(find_run_dirs([root / "2", root])) == 4


def test_corrupt_reported_by_name_rest_complete(tmp_path):
    root = tmp_path / "m"
    make_run(root, 0, ep=episode(td=40.0))
    make_run(root, 1, ep="{\"outcome\": \"success\", ")  # truncated JSON
    make_run(root, 2, ep="[1, 2]")  # not an object
    make_run(root, 3, ep=json.dumps({"td_s": 3.0}))  # no outcome
    make_run(root, 4, ep=episode(td=44.0))
    (root / "5" / ".hydra").mkdir(parents=True)
    (root / "5" / ".hydra" / "config.yaml").write_text("a: [unclosed\n")
    col = collect_runs([root])
    names = sorted(f for f, _ in col.corrupt)
    assert names == sorted(str((root / n).resolve() / f) for n, f in
                           (("1", "episode.json"), ("2", "episode.json"), ("3", "episode.json"),
                            ("5", ".hydra/config.yaml")))
    assert all(why for _, why in col.corrupt)
    c = col.counts()
    assert c["corrupt"] == 4 and c["used"] == 2
    assert sorted(col.complete["td_s"]) == [40.0, 44.0]


def test_labels_from_choices_overrides_and_numbers(tmp_path):
    root = tmp_path / "m"
    run = make_run(root, 0, "dra", "c6p6", seed=7, loc="over", pred="under", ep=episode(),
                   overrides=["controller.risk.model=exact"], risk={"model": "exact"})
    row, bad = read_run(run)
    assert not bad
    assert (row["controller"], row["scenario"], row["seed"]) == ("dra", "c6p6", 7)
    assert (row["loc_setup"], row["pred_setup"]) == ("over", "under")
    assert row["alpha"] == 1e-3 and row["sigma_init"] == 0.05 and row["kappa_pred"] == 1.2
    assert row["risk.model"] == "exact" and row["ov:controller.risk.model"] == "exact"
    assert row["status"] == "success" and row["job_num"] == 0
    # without hydra.yaml choices and overrides: labels from the config's numbers
    run2 = make_run(root, 1, "ducct", "c9p9", loc="under", pred="over", ep=episode(), choices=False)
    (run2 / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump([]))
    row2, _ = read_run(run2)
    assert (row2["controller"], row2["scenario"]) == ("ducct", "c9p9")  # controller.name, scenario.name
    assert (row2["loc_setup"], row2["pred_setup"]) == ("under", "over")
    assert infer_loc_setup(0.7) is None and infer_pred_setup(0.01, 1.0) == "standard"


def test_nan_metrics_and_failed(tmp_path):
    root = tmp_path / "m"
    make_run(root, 0, "vanilla", ep='{"outcome": "timeout", "success": false, "apr": NaN, "td_s": 150.0}')
    make_run(root, 1, ep={"outcome": "failed", "success": False, "error": "ValueError: x"})
    col = collect_runs([root])
    s = col.summary.set_index("job_num")
    assert s.loc[0, "status"] == "timeout" and np.isnan(s.loc[0, "apr"])
    assert s.loc[1, "status"] == "failed" and s.loc[1, "error"] == "ValueError: x"
    assert col.counts()["failed"] == 1 and col.counts()["used"] == 1


def test_extra_and_missing_episode_keys_are_tolerated(tmp_path):
    """Keys other helpers add (sf_1hz, n_nonfinite_*, a config hash, nested dicts) become
    columns or are skipped; a run without cr_pct gives NaN there, not an error."""
    from sim.harness import reference
    from sim.harness.report.tables import baseline_table

    root = tmp_path / "m"
    make_run(root, 0, "ducct", "c3p3", 0, ep=episode(sf_1hz=1.5, n_nonfinite_cmd=0, config_hash="ab12",
                                                     realism={"jerk_s": 0.1}, path_s=[1, 2]))
    ep = episode(td=44.0)
    del ep["cr_pct"]
    make_run(root, 1, "ducct", "c3p3", 1, ep=ep)
    s = collect_runs([root]).summary
    assert (s["status"] == "success").all()
    assert s.loc[0, "sf_1hz"] == 1.5 and s.loc[0, "config_hash"] == "ab12" and "realism" not in s
    assert np.isnan(s.loc[1, "cr_pct"])
    t = baseline_table(s, reference.baseline())
    cr = [c[0] for c in t.columns].index("CR [%] ↓")
    assert t.rows[0][cr].text == "1.00 (—)"  # the one run that has it

"""The report's labels for a component of the user's (docs/extending.md, issue 31).

``ducct-run controller._target_=my_ext.straight.StraightToGoal`` keeps Hydra's default
controller group (``ducct``, ``controller.name: ducct``): the report must call the run by
its class, never DUCCT-MPPI, and never set the paper's values beside it. A user's yaml
(``controller=straight``) keeps its own name. A predictor of the user's under
``controller=dra`` is a variant named by its class. Hand-made run folders
(tests/report/report_fakes.py).
"""

from __future__ import annotations

from report_fakes import episode, make_run, table_cell

from sim.harness import reference, runfolder
from sim.harness.report.build import build_report
from sim.harness.report.collect import collect_runs
from sim.harness.report.variants import item_label

PAPER = {"world": {"goal": [38.0, 3.0]}, "episode": {"time_limit_s": 150.0}, "controller": {"mppi": {"K": 400}}}
STRAIGHT = "my_ext.straight.StraightToGoal"
CV = "my_ext.cv_predictor.ConstantVelocityPredictor"
OURS_PRED = "ducct.estimation.prediction.GoalDirectedPredictor"


def _with(extra: dict) -> dict:
    cfg = {k: dict(v) for k, v in PAPER.items()}
    for k, v in extra.items():
        cfg[k] = {**cfg.get(k, {}), **v}
    return cfg


def _controllers(tmp_path):
    root = tmp_path / "ctl"
    ours = make_run(root, 0, "ducct", "c6p6", 0, ep=episode(td=50.0),
                    config=_with({"controller": {"_target_": "ducct.planning.controller.Controller"}}))
    cli = make_run(root, 1, "ducct", "c6p6", 0, ep=episode(td=60.0), overrides=[f"controller._target_={STRAIGHT}"],
                   config=_with({"controller": {"_target_": STRAIGHT, "speed": 0.6}}))
    yml = make_run(root, 2, "straight", "c6p6", 0, ep=episode(td=70.0),
                   config=_with({"controller": {"_target_": STRAIGHT, "speed": 0.7}}))
    return root, ours, cli, yml


def test_controller_label_is_the_users_class_not_ducct(tmp_path):
    root, ours, cli, yml = _controllers(tmp_path)
    s = collect_runs([root]).summary.set_index("run_dir")
    assert s.at[str(ours), "controller"] == "ducct"
    assert s.at[str(cli), "controller"] == "StraightToGoal"  # the CLI override: the class, not the default group
    assert s.at[str(yml), "controller"] == "straight"  # the user's yaml: the name the user gave it
    assert s.at[str(ours), "setup"] == "paper"
    assert s.at[str(cli), "setup"] == "controller=StraightToGoal"
    assert s.at[str(cli), "paper_diff"] == "controller._target_=StraightToGoal (paper: ours)"


def test_baseline_table_rows_and_paper_values(tmp_path):
    root, *_ = _controllers(tmp_path)
    rep = build_report([root], tmp_path / "out", make_figures=False)
    t = rep.tables["baseline"]
    names = [r[1].text for r in t.rows]
    assert "StraightToGoal" in names and "straight" in names and "DUCCT-MPPI" in names
    assert names.count("DUCCT-MPPI") == 1  # the user's controller never pooled into (or named as) ours
    assert table_cell(t, ["c6p6", "DUCCT-MPPI"], "TD [s] ↓").text == "50.00 (—)"
    assert [[c.text for c in r[:2]] for r in t.companion.rows] == [["c6p6", "DUCCT-MPPI"]]  # paper: ours only
    md = (tmp_path / "out" / "report.md").read_text()
    assert "None" not in md.replace("Nones", "")


def test_users_predictor_is_a_variant_named_by_its_class(tmp_path):
    root = tmp_path / "pred"
    make_run(root, 0, "dra", "c6p6", 0, ep=episode(td=50.0), config=_with({"prediction": {"_target_": OURS_PRED}}))
    make_run(root, 1, "dra", "c6p6", 0, ep=episode(td=55.0), overrides=[f"prediction._target_={CV}"],
             config=_with({"prediction": {"_target_": CV}}))
    rep = build_report([root], tmp_path / "out", make_figures=False)
    t = rep.tables["baseline"]
    labels = sorted(r[2].text for r in t.rows)
    assert labels == ["prediction=ConstantVelocityPredictor", "prediction=GoalDirectedPredictor"], labels  # by the resolved class
    assert table_cell(t, ["c6p6", "DRA-MPPI", "prediction=ConstantVelocityPredictor"], "TD [s] ↓").text \
        == "55.00 (—)"


def test_item_label_of_target_keys():
    assert item_label("cfg:controller._target_", STRAIGHT) == "controller=StraightToGoal"
    assert item_label("cfg:prediction._target_", CV) == "prediction=ConstantVelocityPredictor"
    assert item_label("cfg:controller.critics.centre_line._target_", "my_ext.critics.CentreLine") \
        == "critics.centre_line=CentreLine"
    assert item_label("cfg:controller.critics.centre_line._target_", None) == "critics.centre_line=none"
    assert item_label("ov:prediction._target_", None) == "prediction=default"


def test_runfolder_helpers():
    cfg = {"controller": {"name": "ducct", "_target_": STRAIGHT, "critics": {"c": {"_target_": "u.C"}}},
           "prediction": {"_target_": OURS_PRED}, "hydra": {"x": {"_target_": "hydra_user.X"}}}
    assert runfolder.user_targets(cfg) == {"controller._target_": STRAIGHT, "controller.critics.c._target_": "u.C"}
    assert runfolder.controller_name(cfg) == "StraightToGoal"
    assert runfolder.controller_name(cfg, "straight") == "straight"
    assert runfolder.controller_name({"controller": {"name": "dra"}}) == "dra"
    assert runfolder.controller_name({}) is None


def test_viewer_title_names_the_users_class():
    from viewer.data import world_info_from_config

    info = world_info_from_config({"controller": {"name": "ducct", "_target_": STRAIGHT},
                                   "scenario": {"name": "c6p6"}, "seed": 0})
    assert info.title == "StraightToGoal c6p6 seed 0"
    ours = world_info_from_config({"controller": {"name": "dra", "_target_": "ducct.planning.controller.Controller"},
                                   "scenario": {"name": "c6p6"}, "seed": 1})
    assert ours.title == "dra c6p6 seed 1"


def test_a_value_set_in_a_users_yaml_is_named_by_its_value_not_default(tmp_path):
    """docs/extending.md's cv_cli / cv_yaml: one run overrides prediction.sigma_rate on the
    command line, the other takes it from its own yaml (no override): the variants are named
    by the resolved values, never "default" for the yaml's."""
    root = tmp_path / "cv"
    make_run(root, 0, "dra", "c6p6", 0, ep=episode(td=50.0), overrides=[f"prediction._target_={CV}", "+prediction.sigma_rate=0.5"],
             config=_with({"prediction": {"_target_": CV, "sigma_rate": 0.5}}))
    make_run(root, 1, "dra", "c6p6", 0, ep=episode(td=55.0), config=_with({"prediction": {"_target_": CV, "sigma_rate": 0.3}}))
    rep = build_report([root], tmp_path / "out", make_figures=False)
    labels = sorted(r[2].text for r in rep.tables["baseline"].rows)
    assert labels == ["prediction.sigma_rate=0.3", "prediction.sigma_rate=0.5"], labels

"""The viewer on what the harness really writes and streams: a short DUCCT episode.

One c3p3 episode (1 s, 20 steps) is run through ``sim.harness.episode`` into a run
folder (plus Hydra's ``.hydra/config.yaml``); the replay scene is built from it, and the
live hook is fed a real episode loop.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from sim.harness.app import CONF_DIR
from sim.harness.episode import run_episode
from sim.harness.schema import register_configs, to_config
from viewer.scene import NODES, PED_RING_N, ViewOptions, build_frame

register_configs()

OVERRIDES = ["controller=ducct", "scenario=c3p3", "seed=1", "episode.time_limit_s=1.0", "log.record_every=2",
             "log.n_rollouts=24"]


def _dcfg(overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


@pytest.fixture(scope="module")
def real_run(tmp_path_factory):
    dcfg = _dcfg(OVERRIDES)
    out = tmp_path_factory.mktemp("episode") / "run"
    (out / ".hydra").mkdir(parents=True)
    OmegaConf.save(dcfg, out / ".hydra" / "config.yaml")
    run_episode(to_config(dcfg), out)
    return out


def test_replay_scene_from_a_recorded_episode(real_run):
    from viewer.data import load_run

    run = load_run(real_run)
    cfg = to_config(_dcfg(OVERRIDES))
    T, R = cfg.controller.mppi.T, 24
    assert run.n_steps == 20 and run.n_cycles == 10 and run.info.T == T
    assert run.info.title == "ducct c3p3 seed 1"
    assert run.info.l_combined == pytest.approx(cfg.controller.risk.l_robot + cfg.controller.risk.l_person)
    assert (run.info.length, run.info.width) == (cfg.world.corridor_length, cfg.world.corridor_width)
    frame = build_frame(run.snapshot(19), run.info, ViewOptions(horizon=10, tube_stride=5, ellipse_n=24))
    assert set(frame.nodes) == set(NODES)
    assert frame.nodes["/plan/rollouts"].points.shape == (R * T, 2, 3)
    assert frame.nodes["/plan/nominal"].points.shape == (T, 2, 3)
    assert len(frame.nodes["/plan/robot_tube"]) == len(range(0, T + 1, 5)) * 24  # DUCCT has a robot tube
    cyc = run.snapshot(19).cycle
    n_tubes = int((cyc.tube_ids >= 0).sum())
    assert frame.status["n_tubes"] == n_tubes
    if n_tubes:  # c3p3 pedestrians are detected from the start
        assert len(frame.nodes["/peds/tube_h"]) == n_tubes * 24
        assert frame.nodes["/field/p_joint"].values.max() > 0.0
    truth = run.robot_pose[19]
    assert (frame.nodes["/robot/true"].x, frame.nodes["/robot/true"].y) == pytest.approx(tuple(truth[:2]))
    assert frame.count("/peds/true") == int(np.isfinite(run.ped_pos[19]).all(1).sum()) * PED_RING_N
    # replay stepping changes what is shown
    f0 = build_frame(run.snapshot(0), run.info, ViewOptions(horizon=10))
    assert not np.allclose(f0.nodes["/plan/rollouts"].points, frame.nodes["/plan/rollouts"].points)
    assert len(f0.nodes["/robot/trail"] or []) < len(frame.nodes["/robot/trail"])


def test_cli_exports_the_recorded_episode(real_run, tmp_path):
    from viewer.cli import main

    assert main([str(real_run), "--export", str(tmp_path / "r.html")]) == 0
    html = (tmp_path / "r.html").read_text()
    assert "__VISER_EMBED_DATA__" in html


def test_live_hook_in_a_real_episode_loop(free_port, monkeypatch):
    from viewer.live import make_live_callback

    dcfg = _dcfg(["controller=ducct", "scenario=c3p3", "episode.time_limit_s=0.5", f"viewer.port={free_port}",
                  "log.n_rollouts=16", "viewer.live=true"])
    cfg = to_config(dcfg)
    live = make_live_callback(cfg)
    try:
        monkeypatch.setattr(live.server, "get_clients", lambda: {1: SimpleNamespace()})
        live.pace.value = False
        live.min_interval_s = 0.0
        run_episode(cfg, None, on_step=live)
        assert live.draws == 10 and live.frame.status["step"] == 9
        assert live.frame.nodes["/plan/rollouts"].points.shape == (16 * cfg.controller.mppi.T, 2, 3)
        assert live.frame.nodes["/plan/robot_tube"] is not None
        assert live.nodes.handles["/robot/true"].position[0] == pytest.approx(live._trail[-1][0])
    finally:
        live.close()


def test_replay_of_a_vanilla_episode_has_no_risk_layers(tmp_path):
    from viewer.data import load_run
    from viewer.hud import risk_plot

    dcfg = _dcfg(["controller=vanilla", "scenario=c3p3", "episode.time_limit_s=0.5", "log.n_rollouts=8"])
    (tmp_path / ".hydra").mkdir()
    OmegaConf.save(dcfg, tmp_path / ".hydra" / "config.yaml")
    run_episode(to_config(dcfg), tmp_path)
    run = load_run(tmp_path)
    assert np.isnan(run.p_hat).all()
    frame = build_frame(run.snapshot(9), run.info, ViewOptions(horizon=5))
    assert frame.nodes["/plan/robot_tube"] is None  # vanilla has no UT tube
    assert frame.nodes["/plan/rollouts"].points.shape == (8 * run.info.T, 2, 3)
    assert frame.nodes["/plan/footprint"] is not None  # at the nominal, without a covariance
    plot = risk_plot(run.t, run.p_hat, run.c_t)
    assert plot.rgba.shape[2] == 4 and plot.rgba.shape[1] > plot.rgba.shape[0]

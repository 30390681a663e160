"""Scenario YAMLs match the ScenarioConfig schema and describe the paper's layouts."""

from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from sim.world.scenario import PedestrianSpec, ScenarioConfig, sample_pedestrians
from sim.world.world import WorldConfig

CONF = Path(__file__).resolve().parents[2] / "conf"


def _load(name: str) -> ScenarioConfig:
    cfg = OmegaConf.merge(OmegaConf.structured(ScenarioConfig), OmegaConf.load(CONF / "scenario" / f"{name}.yaml"))
    sc = OmegaConf.to_object(cfg)
    assert isinstance(sc, ScenarioConfig)
    return sc


def test_world_yaml_matches_schema_and_defaults():
    cfg = OmegaConf.merge(OmegaConf.structured(WorldConfig), OmegaConf.load(CONF / "world" / "default.yaml"))
    wc = OmegaConf.to_object(cfg)
    assert wc == WorldConfig()


def test_empty():
    sc = _load("empty")
    assert sc.name == "empty" and sc.pedestrians == []


@pytest.mark.parametrize("name,n", [("c3p3", 3), ("c6p6", 6), ("c9p9", 9)])
def test_layouts(name, n):
    sc = _load(name)
    assert sc.name == name
    assert all(isinstance(p, PedestrianSpec) for p in sc.pedestrians)
    kinds = [p.kind for p in sc.pedestrians]
    assert kinds.count("crossing") == n and kinds.count("passing") == n
    starts = np.array([p.start for p in sc.pedestrians])
    assert np.all((starts[:, 0] > 0.5) & (starts[:, 0] < 39.5) & (starts[:, 1] >= 0.5) & (starts[:, 1] <= 5.5))
    # starts well apart from each other and from the robot start (2, 3)
    d = np.linalg.norm(starts[:, None] - starts[None], axis=-1) + 99 * np.eye(len(starts))
    assert d.min() > 1.4
    assert np.linalg.norm(starts - [2.0, 3.0], axis=1).min() > 5.0
    for p in sc.pedestrians:
        w = np.array(p.waypoints)
        assert w.shape[0] >= 2
        if p.kind == "crossing":  # across the corridor at a fixed x
            assert np.ptp(w[:, 0]) == 0.0 and w[:, 1].min() == pytest.approx(0.5) and w[:, 1].max() == pytest.approx(5.5)
        else:  # along the corridor at a fixed lane, first towards the robot (-x)
            assert np.ptp(w[:, 1]) == 0.0 and np.ptp(w[:, 0]) > 30.0
            assert w[0, 0] < p.start[0]
    # crossings spread along x
    xs = sorted({p.waypoints[0][0] for p in sc.pedestrians if p.kind == "crossing"})
    assert len(xs) == n and xs[-1] - xs[0] >= 20.0


def test_jitter_reproducible_and_seed_dependent():
    sc = _load("c6p6")
    a = sample_pedestrians(sc, np.random.default_rng(5))
    b = sample_pedestrians(sc, np.random.default_rng(5))
    c = sample_pedestrians(sc, np.random.default_rng(6))
    sa = np.array([p.start for p in a])
    assert np.array_equal(sa, np.array([p.start for p in b]))
    assert not np.allclose(sa, np.array([p.start for p in c]))
    assert [p.speed for p in a] == [p.speed for p in b]
    base = np.array([p.start for p in sc.pedestrians])
    assert 0.0 < np.abs(sa - base).max() < 1.5
    # waypoints are never jittered
    for p, spec in zip(a, sc.pedestrians):
        assert np.array_equal(p.waypoints, np.array(spec.waypoints))


def test_jitter_statistics():
    sc = ScenarioConfig(
        name="t",
        pedestrians=[PedestrianSpec(start=[20.0, 3.0], waypoints=[[5.0, 3.0]], speed=1.0)] * 4000,
        start_jitter_std=0.2,
        speed_jitter_std=0.1,
    )
    peds = sample_pedestrians(sc, np.random.default_rng(0))
    s = np.array([p.start for p in peds])
    v = np.array([p.speed for p in peds])
    assert s.std(axis=0) == pytest.approx([0.2, 0.2], rel=0.06)
    assert v.std() == pytest.approx(0.1, rel=0.06)


def test_bad_kind_rejected():
    with pytest.raises(ValueError, match="kind must be one of"):
        PedestrianSpec(kind="loitering", waypoints=[[1.0, 1.0]])


# ----------------------------------------------------------------------------- validation up front (issue 31 §5)

@pytest.mark.parametrize("spec,needle", [
    (dict(kind="walking"), "kind must be one of passing | crossing, got 'walking'"),
    (dict(speed=0.0), "speed must be > 0 [m/s], got 0.0"),
    (dict(speed=-0.5), "speed must be > 0 [m/s], got -0.5"),
    (dict(phase_s=-1.0), "phase_s must be >= 0"),
    (dict(waypoints=[]), "waypoints must be one or more"),
])
def test_pedestrian_spec_refuses_bad_values(spec, needle):
    base = dict(kind="passing", start=[10.0, 3.0], waypoints=[[5.0, 3.0]], speed=1.0)
    with pytest.raises(ValueError) as exc:
        PedestrianSpec(**{**base, **spec})
    assert needle in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.parametrize("start,wps,needle", [
    ([80.0, 3.0], [[5.0, 3.0]], "pedestrians[0].start = [80, 3]"),
    ([10.0, 3.0], [[5.0, 6.1]], "pedestrians[0].waypoints[0] = [5, 6.1]"),
    ([10.0, 0.1], [[5.0, 3.0]], "pedestrians[0].start = [10, 0.1]"),          # inside the wall's radius
    ([10.0, 3.0], [[5.0, 3.0], [39.9, 3.0]], "pedestrians[0].waypoints[1] = [39.9, 3]"),
])
def test_layout_outside_the_corridor_or_in_a_wall(start, wps, needle):
    from sim.world.scenario import check_layout

    sc = ScenarioConfig(pedestrians=[PedestrianSpec(start=start, waypoints=wps)])
    with pytest.raises(ValueError) as exc:
        check_layout(sc, 40.0, 6.0, 0.25)
    assert needle in str(exc.value) and "[0.25, 39.75] x [0.25, 5.75]" in str(exc.value)
    # the edge itself (one radius from the wall) is allowed
    check_layout(ScenarioConfig(pedestrians=[PedestrianSpec(start=[0.25, 5.75], waypoints=[[39.75, 0.25]])]),
                 40.0, 6.0, 0.25)


@pytest.mark.parametrize("name", ["c3p3", "c6p6", "c9p9"])
def test_shipped_layouts_pass(name):
    from sim.world.scenario import check_layout

    check_layout(_load(name), 40.0, 6.0, WorldConfig().ped_radius)


@pytest.mark.parametrize("arg,needle", [
    ("scenario.pedestrians.0.start=[80.0,3.0]", "outside the corridor"),
    ("scenario.pedestrians.0.speed=-1.0", "speed must be > 0"),
    ("scenario.pedestrians.0.kind=walking", "kind must be one of"),
    ("scenario.pedestrians.0.waypoints=[[10.0,6.0]]", "inside a wall"),
])
def test_cli_bad_scenario_exits_2_and_writes_nothing(arg, needle, tmp_path):
    import subprocess
    import sys

    res = subprocess.run([sys.executable, "-m", "sim.harness.app", arg, f"hydra.run.dir={tmp_path}/run"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ducct-run: error:") and needle in lines[0]
    assert not (tmp_path / "run").exists()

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
    sc = ScenarioConfig(pedestrians=[PedestrianSpec(kind="loitering", waypoints=[[1.0, 1.0]])])
    with pytest.raises(ValueError):
        sample_pedestrians(sc, np.random.default_rng(0))


def test_nominal_speed_fallback():
    sc = ScenarioConfig(pedestrians=[PedestrianSpec(waypoints=[[1.0, 1.0]], speed=0.0)])
    assert sample_pedestrians(sc, np.random.default_rng(0), nominal_speed=1.2)[0].speed == 1.2

"""The stack builder, the component schema and the run-folder module's shared pieces."""

import hashlib
import json

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from ducct.navigation.navigator import Navigator
from ducct.estimation.localization import AmclLocalizer
from ducct.estimation.prediction import GoalDirectedPredictor
from ducct.estimation.tracking import PedestrianTracker
from ducct.messages import CycleRecord, PredictionTube
from ducct.planning.controller import Controller
from sim.harness import runfolder
from sim.harness.app import CONF_DIR, config_hash
from sim.harness.schema import register_configs, to_config
from sim.harness.stack import GroundTruthLocalizer, build_stack
from sim.world.world import World

register_configs()


def _dcfg(overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def _stack(overrides):
    cfg = to_config(_dcfg(overrides))
    world = World(cfg.world, cfg.scenario, np.random.default_rng(0))
    world.reset()
    return build_stack(cfg, world, torch.device("cpu"), np.random.default_rng(1), torch.Generator().manual_seed(0))


def test_defaults_build_our_classes_with_the_navigator_around_the_controller():
    st = _stack(["scenario=empty"])
    assert type(st.localizer) is AmclLocalizer and type(st.tracker) is PedestrianTracker
    assert type(st.predictor) is GoalDirectedPredictor and type(st.controller) is Controller
    assert st.online is None and type(st.navigator) is Navigator and st.navigator.controller is st.controller
    gt = _stack(["scenario=empty", "localization=ground_truth", "calibration/online=aci"])
    assert type(gt.localizer) is GroundTruthLocalizer and gt.online is not None


def test_a_localizer_of_ours_must_match_its_kind():
    with pytest.raises(ValueError, match="localization._target_ sim.harness.stack.GroundTruthLocalizer is not the "
                                         "amcl localizer"):
        to_config(_dcfg(["localization._target_=sim.harness.stack.GroundTruthLocalizer"]))


def test_config_hash_leaves_out_only_the_targets_of_our_classes():
    def plain_hash(dcfg):  # the hash as it was before components had targets: no _target_ keys at all
        cont = OmegaConf.to_container(dcfg, resolve=True)

        def drop(d):
            return {k: drop(v) for k, v in d.items() if k != "_target_"} if isinstance(d, dict) else d
        return hashlib.sha256(json.dumps(drop(cont), sort_keys=True, default=str).encode()).hexdigest()

    for ovs in (["controller=vanilla"], ["localization=ground_truth"]):
        assert config_hash(_dcfg(ovs)) == plain_hash(_dcfg(ovs))
    mine = _dcfg(["controller._target_=ducct.planning.controller.Controller2"])  # not resolved by the hash
    assert config_hash(mine) != plain_hash(mine)


def test_the_hash_reads_our_default_targets_from_the_composition_schema():
    from sim.harness.jobconfig import default_targets
    from sim.harness.schema import COMPONENTS, ViewerConfig

    ours = {f"{path}._target_": comp.default for path, comp in COMPONENTS.items()}
    assert default_targets() == {**ours, "viewer._target_": ViewerConfig._target_}


def test_rollout_subset_strides_evenly_over_the_batch():
    assert runfolder.rollout_subset(10, 4).tolist() == [0, 3, 6, 9]
    assert runfolder.rollout_subset(9, 3).tolist() == [0, 4, 8]
    assert runfolder.rollout_subset(3, 48).tolist() == [0, 1, 2]
    assert runfolder.rollout_subset(0, 48).tolist() == []


def test_live_cycle_is_the_recorded_cycle():
    """viewer.live converts a cycle as record.npz stores it (the same striding and rounding)."""
    from viewer.live import cycle_from_record

    g = torch.Generator().manual_seed(3)
    K, T = 10, 4
    rec = CycleRecord(rollouts=torch.randn(K, T + 1, 3, generator=g), weights=torch.rand(K, generator=g),
                      rejected=torch.arange(K) % 3 == 0, critic_costs={"goal": torch.rand(K, generator=g)},
                      nominal=torch.randn(T + 1, 3, generator=g), u_star=torch.zeros(T, 2),
                      risk=torch.rand(K, T, generator=g), p_exec=0.25)
    tube = PredictionTube(np.array([7]), torch.zeros(1, 2), torch.randn(1, T, 2, generator=g),
                          torch.eye(2).expand(1, T, 2, 2).clone())
    live = cycle_from_record(rec, tube, 4, step=6, T=T)
    stored = runfolder.cycle_arrays(rec, tube, 4, T, {7: 0})
    idx = [0, 3, 6, 9]
    assert np.array_equal(live.rollouts, rec.rollouts[idx].numpy().astype(np.float16).astype(np.float32))
    assert np.array_equal(live.rollouts, stored["rollouts"].astype(np.float32))
    assert np.array_equal(live.rejected, [True, True, True, True]) and live.tube_ids.tolist() == [7]
    assert np.array_equal(live.critic_costs["goal"], rec.critic_costs["goal"][idx].numpy().astype(np.float32))


def test_a_plan_only_record_has_no_rollouts_and_its_cycle_arrays_are_empty():
    nominal = torch.zeros(41, 3)
    rec = CycleRecord.plan_only(nominal, torch.zeros(40, 2))
    a = runfolder.cycle_arrays(rec, None, 48, 40, {1: 0, 2: 1})
    assert a["rollouts"].shape == (0, 41, 3) and a["critic_costs"].shape == (0, 0)
    assert a["tube_ids"].tolist() == [-1, -1] and np.isnan(a["robot_tube_cov"]).all() and np.isnan(a["p_exec"])

"""Whole-config checks run before anything runs (``Config.__post_init__``, issue 13).

One mechanism over the typed config tree: every number anywhere in it (nested
dataclasses, critic dicts, lists such as ``world.goal``) must be finite, and the keys
matched by ``RULES`` (dotted paths, ``fnmatch`` patterns) must be in range; then the
cross-key checks (dt written once, planner horizon within the predictor's, start and
goal inside the corridor, pedestrian starts and waypoints inside it and off the walls, seed within numpy's SeedSequence/torch range, device
present) and a memory estimate against ``memory_budget_gib``. Each failure is one
``ValueError`` line naming the key and the valid range.
"""

from __future__ import annotations

import math
from dataclasses import fields, is_dataclass
from fnmatch import fnmatch

from sim.world.scenario import check_layout

SEED_MAX = 2**32 - 1  # numpy SeedSequence / torch manual_seed accept any int in 0..2**64-1; keep 32-bit

POSITIVE = (
    "*.dt", "episode.*", "world.corridor_*", "world.ped_radius", "world.ped_mass", "world.robot.radius",
    "world.robot.mass", "world.robot.v_max", "world.robot.w_max", "world.robot.*_accel", "world.wall_thickness",
    "world.lidar.range_max", "world.lidar.rate_hz", "world.detection.range", "world.detection.rate_hz",
    "world.social_force.nominal_speed", "world.social_force.max_speed", "world.social_force.relaxation_time",
    "world.social_force.obstacle_sigma", "world.social_force.goal_radius", "world.social_force.agent_radius",
    "localization.amcl.sigma_hit",
    "localization.amcl.field_resolution", "localization.amcl.laser_likelihood_max_dist",
    "calibration.prediction.kappa_pred", "tracking.drop_timeout", "memory_budget_gib",
)
AT_LEAST_ONE = (
    "world.physics_substeps", "world.solver_iterations", "world.lidar.beams", "localization.amcl.n_particles",
    "localization.amcl.max_beams", "localization.amcl.resample_interval", "tracking.min_hits",
)
NON_NEGATIVE = (
    "world.odometry.*", "world.lidar.range_std", "world.lidar.range_min", "world.detection.std",
    "world.collision_slop", "tracking.process_noise", "tracking.measurement_std", "tracking.init_velocity_std",
    "prediction.process_noise", "calibration.*", "localization.amcl.initial_cov", "localization.amcl.alpha_scale",
    "localization.amcl.z_*", "scenario.*_jitter_std", "controller.critics.*.weight", "controller.risk.weight",
    "controller.mppi.gamma", "controller.mppi.noise_std", "world.social_force.*_factor",
)
RULES = ((POSITIVE, lambda v: v > 0, "> 0"), (AT_LEAST_ONE, lambda v: v >= 1, ">= 1"),
         (NON_NEGATIVE, lambda v: v >= 0, ">= 0"))


def leaves(node, path: str = ""):
    """(dotted path, value) of every non-container value in a config object tree."""
    if is_dataclass(node):
        for f in fields(node):
            yield from leaves(getattr(node, f.name), f"{path}{f.name}.")
    elif isinstance(node, dict):
        for k, v in node.items():
            yield from leaves(v, f"{path}{k}.")
    elif isinstance(node, (list, tuple)):
        for i, v in enumerate(node):
            yield from leaves(v, f"{path[:-1]}[{i}].")
    else:
        yield path[:-1], node


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def check_values(cfg) -> None:
    """Finite numbers everywhere; RULES' ranges on the keys they match."""
    for path, v in leaves(cfg):
        if not _number(v):
            continue
        if not math.isfinite(v):
            raise ValueError(f"{path} must be a finite number, got {v}")
        key = path.split("[")[0]
        for patterns, ok, text in RULES:
            if any(fnmatch(key, p) for p in patterns) and not ok(v):
                raise ValueError(f"{path} must be {text}, got {v}")


def check_cross(cfg) -> None:
    """Keys that must agree with each other, and the device."""
    if not 0 <= cfg.seed <= SEED_MAX:
        raise ValueError(f"seed must be an integer in 0..{SEED_MAX}, got {cfg.seed}")
    dts = {"world.dt": cfg.world.dt, "controller.mppi.dt": cfg.controller.mppi.dt, "prediction.dt": cfg.prediction.dt}
    if len(set(dts.values())) > 1:
        raise ValueError("dt must be the same everywhere (set world.dt; the others follow it): "
                         + ", ".join(f"{k}={v}" for k, v in dts.items()))
    if cfg.controller.mppi.T > cfg.prediction.T:
        raise ValueError(f"controller.mppi.T ({cfg.controller.mppi.T}) must be <= prediction.T ({cfg.prediction.T})")
    lidar = cfg.world.lidar
    if not lidar.range_min < lidar.range_max:
        raise ValueError(f"world.lidar.range_min ({lidar.range_min}) must be < range_max ({lidar.range_max})")
    L, W = cfg.world.corridor_length, cfg.world.corridor_width
    for key, val, n in (("world.robot_start", cfg.world.robot_start, 3), ("world.goal", cfg.world.goal, 2)):
        if len(val) != n:
            raise ValueError(f"{key} must have {n} numbers ({'x, y, yaw' if n == 3 else 'x, y'}), got {list(val)}")
        if not (0 < val[0] < L and 0 < val[1] < W):
            raise ValueError(f"{key} must be inside the corridor (0, {L}) x (0, {W}), got {list(val)}")
    check_layout(cfg.scenario, L, W, cfg.world.ped_radius)
    check_device(cfg.device)


def check_device(device: str) -> None:
    if device == "cpu":
        return
    import torch

    if not torch.cuda.is_available():
        raise ValueError(f"device={device}: CUDA is not available on this machine (use device=cpu)")
    idx = int(device.split(":")[1]) if ":" in device else 0
    if idx >= torch.cuda.device_count():
        raise ValueError(f"device={device}: only {torch.cuda.device_count()} CUDA device(s) (cuda:0..)")


def memory_estimate(cfg) -> dict[str, float]:
    """Rough peak bytes of the largest buffers, by part (upper bounds of the order of
    magnitude, float32 tensors, float64 numpy):

    * mppi: K (T+1) x 16 floats (controls, noise, clamped copies, states, critic terms)
      x max(1, pedestrians) for the per-pedestrian risk/costmap terms, plus the MC risk's
      6 K T mc_chunk floats (RiskConfig docstring) when estimator=mc;
    * amcl: n_particles x (4 max_beams + 16) doubles (beam end points, weights, state);
    * log: steps x 96 doubles, record.npz cycles x n_rollouts (T+1) 3 floats, and the
      prediction NEES rows steps x pedestrians x T x 4 doubles.
    """
    m, r = cfg.controller.mppi, cfg.controller.risk
    n_ped = max(1, len(cfg.scenario.pedestrians))
    steps = cfg.episode.time_limit_s / cfg.world.dt
    mppi = 4.0 * m.K * (m.T + 1) * 16 * n_ped
    if cfg.controller.use_risk and r.estimator == "mc":
        mppi += 4.0 * 6 * m.K * m.T * r.mc_chunk
    amcl = 8.0 * cfg.localization.amcl.n_particles * (4 * cfg.localization.amcl.max_beams + 16) \
        if cfg.localization.kind == "amcl" else 0.0
    log = 8.0 * steps * (96 + 4 * n_ped * cfg.prediction.T)
    if cfg.log.cycles:
        log += 4.0 * steps / cfg.log.record_every * cfg.log.n_rollouts * (m.T + 1) * 3
    return {"mppi": mppi, "amcl": amcl, "log": log}


def check_memory(cfg) -> None:
    est = memory_estimate(cfg)
    total, budget = sum(est.values()), cfg.memory_budget_gib * 2**30
    if total > budget:
        parts = ", ".join(f"{k} {v / 2**30:.3g}" for k, v in est.items())
        raise ValueError(f"estimated memory {total / 2**30:.3g} GiB ({parts}) exceeds memory_budget_gib="
                         f"{cfg.memory_budget_gib} (lower controller.mppi.K/T, localization.amcl.n_particles, "
                         "episode.time_limit_s, or raise memory_budget_gib)")


def check_config(cfg) -> None:
    check_values(cfg)
    check_cross(cfg)
    check_memory(cfg)

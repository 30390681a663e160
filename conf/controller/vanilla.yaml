# Vanilla MPPI: Nav2's native MPPI critics and a costmap of the walls and the
# *current* pedestrian detections (inflation 0.7 m, decay 3.0). No prediction, no risk.
# MPPI parameters are the paper's (Sec. V-B-2): K 400, T 40, dt 0.05 s, beta 0.25.
name: vanilla
use_risk: false
robot_uncertainty: none
mppi:
  K: 400
  T: 40
  dt: ${world.dt}      # written once: world.dt
  temperature: 0.25
  noise_std: [0.2, 0.4]   # (v [m/s], omega [rad/s]) as Nav2's vx_std, wz_std
  v_min: -0.3
  v_max: 1.0
  w_max: 1.8
  a_max: 2.5
  alpha_max: 3.2
  gamma: 0.015       # Nav2's default and bringup value (issue 11; 0.005 gave AV 0.80 vs the paper's 0.69)
  all_rejected: least_risk   # least_risk | brake (docs/design.md §4)
  fallback_keep: 10
  retry_attempt_limit: 1    # Nav2's: reset + resample once when every rollout collides
path:                # the plan (a point every 0.05 m) pruned to 2.5 m ahead (Nav2 PathHandler)
  resolution: 0.05
  prune_distance: 2.5  # Nav2's 1.5 m is for vx_max 0.5; it must exceed v_max*T*dt = 2 m
failure_tolerance_s: 0.3   # nav2_bringup's controller_server failure_tolerance
compile: false       # true: torch.compile the rollout and critic kernels (faster after a one-off compile)
critics:             # Nav2's critic set and defaults (nav2_mppi_controller README)
  goal: {weight: 5.0, threshold_to_consider: 1.4}
  path_follow: {weight: 5.0, offset_from_furthest: 6, threshold_to_consider: 1.4}
  path_align:
    weight: 10.0
    offset_from_furthest: 20
    trajectory_point_step: 4
    threshold_to_consider: 0.5
    max_path_occupancy_ratio: 0.07   # off while > 7 % of the path up to 2 m is blocked
    occupancy_check_min_distance: 2.0
  path_angle:
    weight: 2.2
    offset_from_furthest: 4
    threshold_to_consider: 0.5
    max_angle_to_furthest: 0.785398
    mode: 0                          # forward preference
  prefer_forward: {weight: 5.0}
  constraint:
    weight: 4.0
    v_max: ${controller.mppi.v_max}
    v_min: ${controller.mppi.v_min}
    w_max: ${controller.mppi.w_max}
  costmap:
    weight: 3.81
    include_pedestrians: true
    inflation_radius: 0.7
    cost_scaling: 3.0
    inscribed_radius: ${controller.risk.l_robot}   # robot radius: lethal within it of a wall
    obstacle_radius: ${controller.risk.l_person}   # lethal within l_robot + l_person (0.8 m) of a detection
    collision_cost: 1.0e4

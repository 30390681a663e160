# Vanilla MPPI: Nav2's native MPPI critics and a costmap of the walls and the
# *current* pedestrian bodies (inflation 0.7 m, decay 3.0), nav2_bringup's values. No prediction, no risk.
# MPPI parameters are the paper's (Sec. V-B-2): K 400, T 40, dt 0.05 s, beta 0.25.
name: vanilla
use_risk: false
robot_uncertainty: none
mppi:
  K: 400
  T: 40
  dt: ${world.dt}      # written once: world.dt
  temperature: 0.25
  noise_std: [0.6, 0.4]   # (v [m/s], omega [rad/s]) Nav2's vx_std, wz_std; vx_std calibrated on seeds 100-119 (docs/results/calibrate-vx-std-s100-119; bringup 0.2)
  v_min: -0.3
  v_max: 1.0
  w_max: 1.8
  a_max: 2.5
  alpha_max: 3.2
  gamma: 0.015       # Nav2's default and bringup value
  all_rejected: least_risk   # least_risk | brake (docs/design.md §4)
  fallback_keep: 10
  colliding_survivors: fallback  # fallback | keep: the fallback also when every survivor collides (docs/results/colliding-survivors-dra-s105-114)
  retry_attempt_limit: 1    # Nav2's: reset + resample once when every rollout collides
path:                # the plan (a point every 0.05 m) pruned to 2.5 m ahead (Nav2 PathHandler)
  resolution: 0.05
  prune_distance: 2.5  # Nav2's 1.5 m is for vx_max 0.5; it must exceed v_max*T*dt = 2 m
failure_tolerance_s: 0.3   # nav2_bringup's controller_server failure_tolerance
compile: false       # true: torch.compile the rollout and critic kernels (faster after a one-off compile)
critics:             # nav2_bringup nav2_params.yaml (Jazzy) FollowPath values (docs/nav2-mppi.md)
  goal: {weight: 5.0, threshold_to_consider: 1.4}
  goal_angle: {weight: 3.0, threshold_to_consider: 0.5}
  path_follow: {weight: 5.0, offset_from_furthest: 5, threshold_to_consider: 1.4}
  path_align:
    weight: 14.0
    offset_from_furthest: 20
    trajectory_point_step: 4
    threshold_to_consider: 0.5
    max_path_occupancy_ratio: 0.05   # off while > 5 % of the path up to 2 m is blocked
    occupancy_check_min_distance: 2.0
  path_angle:
    weight: 2.0
    offset_from_furthest: 4
    threshold_to_consider: 0.5
    max_angle_to_furthest: 1.0
    mode: 0                          # forward preference
  prefer_forward: {weight: 5.0, threshold_to_consider: 0.5}
  constraint:                        # penalises sampled v beyond [v_min, v_max] (samples are not clipped)
    weight: 4.0
    v_max: ${controller.mppi.v_max}
    v_min: ${controller.mppi.v_min}
  costmap:                           # CostCritic + bringup's local_costmap
    weight: 3.81
    include_pedestrians: true
    inflation_radius: 0.7
    cost_scaling: 3.0
    inscribed_radius: 0.22           # local_costmap robot_radius (TurtleBot3)
    obstacle_radius: ${world.ped_radius}   # the body surface the lidar hits: lethal within 0.22 + body radius
    obstacle_max_range: 2.5          # voxel layer scan obstacle_max_range
    collision_cost: 1.0e6
    critical_cost: 300.0
    near_collision_cost: 253
    near_goal_distance: 1.0
    trajectory_point_step: 2
    window_size: 4.0                 # rolling window around the robot: Nav2 README's minimum 2 x vx_max x T dt (bringup's 3 m is that rule for its vx_max 0.5; docs/nav2-mppi.md)
    track_unknown_space: false       # a rollout point outside the window collides (docs/nav2-mppi.md)

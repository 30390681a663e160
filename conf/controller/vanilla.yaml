# Vanilla MPPI: Nav2's native MPPI critics and a costmap of the walls and the
# *current* pedestrian detections (inflation 0.7 m, decay 3.0). No prediction, no risk.
# MPPI parameters are the paper's (Sec. V-B-2): K 400, T 40, dt 0.05 s, beta 0.25.
name: vanilla
use_risk: false
robot_uncertainty: none
mppi:
  K: 400
  T: 40
  dt: 0.05
  temperature: 0.25
  noise_std: [0.2, 0.4]   # (v [m/s], omega [rad/s]) as Nav2's vx_std, wz_std
  v_min: -0.3
  v_max: 1.0
  w_max: 1.8
  a_max: 2.5
  alpha_max: 3.2
  gamma: 0.015       # Nav2's default and bringup value (issue 11; 0.005 gave AV 0.80 vs the paper's 0.69)
  all_rejected: least_risk   # least_risk | brake (DESIGN.md §4)
  fallback_keep: 10
critics:
  goal: {weight: 5.0, threshold: 1.4}
  path_follow: {weight: 5.0, lookahead: 4.0}
  path_align:
    weight: 2.0
    max_path_occupancy_ratio: 0.07   # Nav2's: off while >7% of the reachable path is blocked
    reach: 2.0                       # v_max * T * dt [m]
    occupancy_radius: 0.6            # inscribed + pedestrian radius [m]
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

# WorldConfig (sim/world/world.py) — the simulated corridor world. Hydra group `world`.
corridor_length: 40.0        # [m] along x; walls at x = 0 and x = 40 (closed ends)
corridor_width: 6.0          # [m] along y; walls at y = 0 and y = 6
dt: 0.05                     # control period [s] (20 Hz)
physics_substeps: 10         # pymunk sub-steps per control period (h = 5 ms)
robot_start: [2.0, 3.0, 0.0] # x, y, yaw (facing +x)
goal: [38.0, 3.0]
ped_radius: 0.25             # physical body radius [m]: pymunk shape, lidar hits, body contact (docs/pedestrians.md)
ped_mass: 70.0               # [kg]
wall_thickness: 1.0          # [m] thick static segments outside the corridor (no tunnelling)
collision_slop: 0.002        # pymunk allowed overlap [m]
solver_iterations: 10

robot:                       # RobotConfig (sim/world/robot.py)
  v_max: 1.0                 # [m/s]
  v_min: -1.0                # [m/s]
  w_max: 1.8                 # [rad/s]
  lin_accel: 2.5             # [m/s^2]
  ang_accel: 3.2             # [rad/s^2]
  radius: 0.2                # physical body radius [m] (planning uses l_robot = 0.3)
  mass: 20.0                 # [kg]

odometry:                    # TRUE wheel-odometry noise (fixed; see sim/world/sensors.py)
  a_vv: 0.25                 # sigma_v = a_vv|v| + a_vw|w| + sigma_v_floor   [m/s]
  a_vw: 0.0
  a_wv: 0.05                 # sigma_w = a_wv|v| + a_ww|w| + sigma_w_floor   [rad/s]
  a_ww: 0.2
  sigma_v_floor: 0.002
  sigma_w_floor: 0.002

lidar:                       # LidarConfig: TurtleBot3-LDS-like 2-D lidar
  beams: 360
  range_min: 0.12            # [m]
  range_max: 3.5             # [m]
  angle_min: -3.141592653589793  # first beam relative to the heading [rad]
  rate_hz: 10.0              # scans every 2nd control step; None in between
  range_std: 0.01            # [m]

detection:                   # DetectionConfig: true centre + N(0, std^2 I), by id
  std: 0.05                  # [m]
  range: 8.0                 # [m] from the robot centre (no occlusion)
  rate_hz: 20.0              # every control step

social_force:                # SocialForceConfig: lightsfm / HuNavSim (docs/design.md §5, docs/pedestrians.md)
  desired_factor: 2.0
  relaxation_time: 0.5       # [s]
  obstacle_factor: 10.0
  obstacle_sigma: 0.2        # [m]
  social_factor: 5.0         # HuNavSim (lightsfm default 2.1)
  lambda_: 2.0
  gamma: 0.35
  n: 2.0
  n_prime: 3.0
  nominal_speed: 1.0         # [m/s]
  max_speed: 1.5             # [m/s] speed cap
  goal_radius: 0.3           # [m] waypoint switching radius
  agent_radius: 0.35         # [m] r in the obstacle term (lightsfm Agent::radius; not the body)
  speed_cap: max             # max | desired (lightsfm caps at the desired speed)
  obstacle_aggregation: sum  # sum (lightsfm since 187f677) | mean (lightsfm before)

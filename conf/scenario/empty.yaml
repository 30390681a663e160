# No pedestrians: the robot alone in the 40 m x 6 m corridor (localization / drive checks).
name: empty
pedestrians: []
start_jitter_std: 0.0
speed_jitter_std: 0.0

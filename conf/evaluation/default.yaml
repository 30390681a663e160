# EvaluationConfig (sim/harness/evaluation.py): how every run is scored, whatever the
# controller plans with. The paper's footprints (Sec. V-A): C_t, CR and the online
# calibration's near-collision event use l_robot + l_person = 0.8 m.
l_robot: 0.3            # [m]
l_person: 0.5           # [m]
arrival_tolerance: 0.25 # [m] the navigator believes it arrived (Nav2 goal checker xy_goal_tolerance)

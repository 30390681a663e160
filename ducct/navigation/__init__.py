"""Nav2's navigator (navigation2 Jazzy) as one component of the stack.

It sees what the stack sees (the pose belief, the lidar scan, the static corridor map)
and drives the controller: a global costmap fed by the scan (``costmap``), a NavFn-like
grid planner (``planner``), the behaviour tree of nav2_bt_navigator's
navigate_to_pose_w_replanning_and_recovery.xml (``bt``, ``navigator``), the behaviour
server's Spin / BackUp / Wait (``behaviors``) and the controller server's progress and
goal checkers and failure tolerance (``controller_server``). See docs/navigation.md.
"""

"""The navigator: nav2_bt_navigator's navigate_to_pose_w_replanning_and_recovery.xml
(navigation2 Jazzy) built from ``bt``'s nodes, with its action leaves on this stack:

    RecoveryNode(6) NavigateRecovery
      PipelineSequence NavigateWithReplanning
        RateController(1 Hz)
          RecoveryNode(1) ComputePathToPose
            ComputePathToPose                      (NavfnPlanner on the global costmap)
            Sequence[WouldAPlannerRecoveryHelp, ClearGlobalCostmap-Context]
        RecoveryNode(1) FollowPath
          FollowPath                               (the controller inside the controller server)
          Sequence[WouldAControllerRecoveryHelp, ClearLocalCostmap-Context]
      Sequence
        Fallback[WouldAControllerRecoveryHelp, WouldAPlannerRecoveryHelp]
        RoundRobin RecoveryActions
          Sequence[ClearLocalCostmap-Subtree, ClearGlobalCostmap-Subtree]
          Spin(1.57)  Wait(5.0)  BackUp(0.30, 0.15)

The XML's selector nodes (ControllerSelector, PlannerSelector) always succeed with one
plugin each, and its ``ReactiveFallback[GoalUpdated, RoundRobin]`` is the RoundRobin
here (the goal never changes during an episode), so they are left out.

The global costmap updates itself at its update_frequency (1 Hz) from the latest scan,
as Nav2's costmap thread does, independently of the tree.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ducct.messages import CorridorMap, PlannerInput, PoseBelief, SensorFrame
from ducct.navigation.behaviors import BackUp, Behavior, BehaviorConfig, LocalCollisionChecker, Spin, Wait
from ducct.navigation.bt import (Condition, Fallback, Node, PipelineSequence, RateController, RecoveryNode,
                                 RoundRobin, Sequence, Status)
from ducct.navigation.controller_server import ControllerServerConfig, GoalChecker, ProgressChecker
from ducct.navigation.costmap import CostmapConfig, GlobalCostmap
from ducct.navigation.planner import NavfnPlanner, PlannerConfig

# nav2_msgs action error codes by name (the values differ per action; only names are compared)
CONTROLLER_RECOVERY_CODES = {"unknown", "patience_exceeded", "failed_to_make_progress", "no_valid_control"}
PLANNER_RECOVERY_CODES = {"unknown", "no_valid_path", "timeout"}
PLAN_LOG_STRIDE = 4  # navigator.npz keeps every 4th plan point (NavFn's are half a cell apart: 0.1 m)


@dataclass
class NavigatorConfig:
    """replan_hz: the RateController around ComputePathToPose; navigate_retries /
    follow_path_retries / compute_path_retries: the RecoveryNodes' number_of_retries
    (bringup's tree: 6, 1, 1); costmap / planner / behavior / controller_server: their
    nav2_bringup sections."""

    _target_: str = field(default="ducct.navigation.navigator.Navigator", repr=False)  # the navigator class built
    replan_hz: float = 1.0  # RateController around ComputePathToPose [Hz]
    navigate_retries: int = 6  # NavigateRecovery's number_of_retries (the RoundRobin recoveries)
    follow_path_retries: int = 1  # FollowPath's RecoveryNode (clear the local costmap, retry)
    compute_path_retries: int = 1  # ComputePathToPose's RecoveryNode (clear the global costmap, retry)
    costmap: CostmapConfig = field(default_factory=CostmapConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    behavior: BehaviorConfig = field(default_factory=BehaviorConfig)
    controller_server: ControllerServerConfig = field(default_factory=ControllerServerConfig)

    def __post_init__(self):
        if not self.replan_hz > 0:
            raise ValueError(f"navigator.replan_hz must be > 0, got {self.replan_hz}")
        for key in ("navigate_retries", "follow_path_retries", "compute_path_retries"):
            if getattr(self, key) < 0:
                raise ValueError(f"navigator.{key} must be >= 0, got {getattr(self, key)}")


@dataclass
class Tick:
    """One control step's inputs: the time, the belief, the odometry pose and the
    controller's input."""

    t: float
    belief: PoseBelief
    odom_pose: np.ndarray
    inp: PlannerInput


class Navigator:
    """``tick(t, belief, frame, inp) -> command (2,)``; ``record`` is the controller's cycle
    record when FollowPath ran the controller this step (else None); ``mode`` names what
    commanded (follow_path, spin, wait, backup, none); ``result`` is None while navigating,
    then succeeded or failed; ``events`` lists every finished node of interest."""

    def __init__(self, cfg: NavigatorConfig, corridor: CorridorMap, goal, controller, failure_tolerance_s: float):
        self.cfg = cfg
        g = np.asarray(goal, float)
        self.goal = np.array([g[0], g[1], g[2] if len(g) > 2 else 0.0])  # the goal pose (yaw 0: along the corridor)
        self.controller = controller
        self.costmap = GlobalCostmap(cfg.costmap, corridor)
        self.planner = NavfnPlanner(cfg.planner)
        self.local = LocalCollisionChecker(cfg.costmap.robot_radius)
        cs = cfg.controller_server
        self.progress = ProgressChecker(cs.required_movement_radius, cs.movement_time_allowance)
        self.goal_checker = GoalChecker(cs.xy_goal_tolerance, cs.yaw_goal_tolerance, cs.stateful)
        self.codes = {"follow_path": "none", "compute_path": "none"}
        self.path: np.ndarray | None = None
        self.plans: list[tuple[float, np.ndarray]] = []  # (t, plan every PLAN_LOG_STRIDE-th point) for the log
        self.events: list[dict] = []
        self.step_events: list[str] = []
        self.result: str | None = None
        self.record = None
        self.mode = "none"
        self.cmd = np.zeros(2)
        self.ctx: Tick | None = None
        self.next_costmap_t = 0.0
        self.scan_pose: np.ndarray | None = None
        self.scan = None
        self.plan_ms = 0.0
        self.costmap_ms = 0.0
        self.controller_ms = 0.0  # the controller cycle inside this tick (FollowPath) [ms]
        self.root = self._build(failure_tolerance_s)

    def _build(self, failure_tolerance_s: float) -> Node:
        cfg = self.cfg
        controller_help = lambda: Condition("WouldAControllerRecoveryHelp",  # noqa: E731
                                            lambda: self.codes["follow_path"] in CONTROLLER_RECOVERY_CODES)
        planner_help = lambda: Condition("WouldAPlannerRecoveryHelp",  # noqa: E731
                                         lambda: self.codes["compute_path"] in PLANNER_RECOVERY_CODES)
        plan = RateController("RateController", RecoveryNode(
            "ComputePathToPose", ComputePathToPose(self),
            Sequence("", planner_help(), ClearCostmap(self, self.costmap, "clear_global", "context")),
            cfg.compute_path_retries), cfg.replan_hz)
        follow = RecoveryNode(
            "FollowPath", FollowPath(self, failure_tolerance_s),
            Sequence("", controller_help(), ClearCostmap(self, self.local, "clear_local", "context")),
            cfg.follow_path_retries)
        b = cfg.behavior
        recoveries = RoundRobin(
            "RecoveryActions",
            Sequence("ClearingActions", ClearCostmap(self, self.local, "clear_local", "subtree"),
                     ClearCostmap(self, self.costmap, "clear_global", "subtree")),
            BehaviorNode(self, Spin(b, self.local)), BehaviorNode(self, Wait(b, self.local)),
            BehaviorNode(self, BackUp(b, self.local)))
        return RecoveryNode("NavigateRecovery", PipelineSequence("NavigateWithReplanning", plan, follow),
                            Sequence("", Fallback("", controller_help(), planner_help()), recoveries),
                            cfg.navigate_retries)

    def event(self, kind: str, t_start: float, t_end: float, outcome: str, reason: str = "") -> None:
        self.events.append({"kind": kind, "t_start": t_start, "t_end": t_end, "outcome": outcome, "reason": reason})
        self.step_events.append(f"{kind}:{outcome}" + (f"({reason})" if reason else ""))

    def tick(self, t: float, belief: PoseBelief, frame: SensorFrame, inp: PlannerInput) -> np.ndarray:
        """One control step: the costmaps take the scan, the tree is ticked once."""
        self.record, self.mode, self.cmd, self.step_events = None, "none", np.zeros(2), []
        self.plan_ms = self.costmap_ms = self.controller_ms = 0.0
        if frame.scan is not None:
            self.scan, self.scan_pose = frame.scan, np.asarray(belief.mean, float).copy()
            self.local.update(frame.scan)
        if t + 1e-9 >= self.next_costmap_t:  # the global costmap's own 1 Hz update
            self.next_costmap_t += 1.0 / self.cfg.costmap.update_frequency
            t0 = time.perf_counter()
            if self.scan is not None:
                self.costmap.update(self.scan_pose, self.scan)
            self.costmap_ms = (time.perf_counter() - t0) * 1e3
        if self.result is None:
            self.ctx = Tick(t, belief, np.asarray(frame.odometry.pose, float), inp)
            status = self.root.tick(t)
            if status is not Status.RUNNING:
                self.result = "succeeded" if status is Status.SUCCESS else "failed"
                self.event("navigate", 0.0, t, status.value)
        return self.cmd

    def plan_log(self) -> dict[str, np.ndarray]:
        """navigator.npz: plan_t (P,) replan times, plan_len (P,) points per plan, plan_xy (sum, 2)."""
        return {"plan_t": np.array([t for t, _ in self.plans], dtype=float),
                "plan_len": np.array([len(p) for _, p in self.plans], dtype=np.int64),
                "plan_xy": np.concatenate([p for _, p in self.plans]) if self.plans else np.zeros((0, 2), np.float32)}

    def summary(self) -> dict:
        """Counts for episode.json: replans, FollowPath failures by reason, recoveries by kind."""
        ev = self.events
        out = {"nav_result": self.result or "running",
               "n_replans": sum(e["kind"] == "compute_path" and e["outcome"] == "success" for e in ev),
               "n_replan_failures": sum(e["kind"] == "compute_path" and e["outcome"] == "failure" for e in ev),
               "n_follow_path_failures": sum(e["kind"] == "follow_path" and e["outcome"] == "failure" for e in ev)}
        for reason in ("patience_exceeded", "failed_to_make_progress", "no_valid_control"):
            out[f"n_follow_path_{reason}"] = sum(e["kind"] == "follow_path" and e["reason"] == reason for e in ev)
        for kind in ("clear_local", "clear_global", "spin", "wait", "backup"):
            out[f"n_{kind}"] = sum(e["kind"] == kind for e in ev)
        for kind in ("spin", "backup"):
            out[f"n_{kind}_collision_ahead"] = sum(e["kind"] == kind and e["reason"] == "collision_ahead" for e in ev)
        # one RoundRobin activation ends with one child's success (a failed Spin / BackUp
        # passes on to the next child in the same tick)
        out["n_recoveries"] = sum(e["outcome"] == "success" and (e["kind"] in ("spin", "wait", "backup") or (
            e["kind"] == "clear_global" and e["reason"] == "subtree")) for e in ev)
        out["recovery_s"] = float(sum(e["t_end"] - e["t_start"] for e in ev if e["kind"] in ("spin", "wait", "backup")))
        out["nav_events"] = [e for e in ev if e["kind"] != "compute_path"]  # replans: counted, not listed
        return out


class ComputePathToPose(Node):
    """The planner on the global costmap from the believed pose to the goal; a found path
    goes to the controller (and resets the goal checker, as setPlannerPath)."""

    def __init__(self, nav: Navigator):
        super().__init__("ComputePathToPose")
        self.nav = nav

    def _tick(self, t: float) -> Status:
        nav = self.nav
        t0 = time.perf_counter()
        path = nav.planner.plan(nav.costmap, nav.ctx.belief.mean[:2], nav.goal[:2])
        nav.plan_ms += (time.perf_counter() - t0) * 1e3
        if path is None:
            nav.codes["compute_path"] = "no_valid_path"
            nav.event("compute_path", t, t, "failure", "no_valid_path")
            return Status.FAILURE
        nav.codes["compute_path"] = "none"
        nav.path = path
        nav.plans.append((t, np.concatenate((path[::PLAN_LOG_STRIDE], path[-1:])).astype(np.float32)))
        nav.controller.set_path(path)
        nav.goal_checker.reset()
        nav.event("compute_path", t, t, "success")
        return Status.SUCCESS


class FollowPath(Node):
    """The controller server's FollowPath action. Each tick, as computeControl's loop: goal
    reached -> SUCCESS; the progress checker fails -> FAILURE (failed_to_make_progress);
    else one controller cycle, whose failure (every rollout in collision: NoValidControl)
    sends a zero command and, once the last valid command is more than failure_tolerance
    old, fails FollowPath (patience_exceeded; no_valid_control when the tolerance is 0).
    Ending or being halted resets the controller (publishZeroVelocity resets it)."""

    def __init__(self, nav: Navigator, failure_tolerance_s: float):
        super().__init__("FollowPath")
        self.nav, self.tolerance = nav, float(failure_tolerance_s)
        self.started = False

    def _tick(self, t: float) -> Status:
        nav = self.nav
        ctx = nav.ctx
        if not self.started:
            self.started, self.t_start, self.last_valid = True, t, t
            nav.progress.reset()
            nav.controller.reset()
            if nav.record is not None:  # one controller cycle per control step: a FollowPath restarted
                return Status.RUNNING   # after a failure this step cycles from the next step on
        if nav.goal_checker.reached(ctx.belief.mean, nav.goal):
            return self._finish(t, Status.SUCCESS, "none")
        if not nav.progress.check(t, ctx.odom_pose):
            return self._finish(t, Status.FAILURE, "failed_to_make_progress")
        nav.mode = "follow_path"
        t0 = time.perf_counter()
        u, nav.record = nav.controller.step(ctx.inp)
        nav.controller_ms = (time.perf_counter() - t0) * 1e3
        if not nav.record.failed:
            self.last_valid = t
            nav.cmd = u
            return Status.RUNNING
        nav.cmd = np.zeros(2)
        if self.tolerance == 0.0:
            return self._finish(t, Status.FAILURE, "no_valid_control")
        if self.tolerance > 0 and t - self.last_valid > self.tolerance + 1e-9:
            return self._finish(t, Status.FAILURE, "patience_exceeded")
        return Status.RUNNING

    def _finish(self, t: float, status: Status, code: str) -> Status:
        self.nav.codes["follow_path"] = code
        self.nav.cmd = np.zeros(2)
        self.nav.event("follow_path", self.t_start, t, status.value, "" if code == "none" else code)
        return status

    def _reset(self) -> None:
        if self.started:
            self.nav.controller.reset()
        self.started = False


class ClearCostmap(Node):
    """ClearEntireCostmap on ``target`` (the global costmap or the local one)."""

    def __init__(self, nav: Navigator, target, kind: str, where: str):
        super().__init__(kind)
        self.nav, self.target, self.kind, self.where = nav, target, kind, where

    def _tick(self, t: float) -> Status:
        self.target.clear()
        self.nav.event(self.kind, t, t, "success", self.where)
        return Status.SUCCESS


class BehaviorNode(Node):
    """A behaviour server action (Spin, Wait, BackUp): started on activation, then cycled."""

    def __init__(self, nav: Navigator, behavior: Behavior):
        super().__init__(behavior.kind)
        self.nav, self.behavior, self.started = nav, behavior, False

    def _tick(self, t: float) -> Status:
        nav = self.nav
        if not self.started:
            self.started = True
            self.behavior.start(t, nav.ctx.odom_pose)
        status, cmd = self.behavior.cycle(t, nav.ctx.odom_pose)
        nav.mode, nav.cmd = self.behavior.kind, np.asarray(cmd, float)
        if status == "running":
            return Status.RUNNING
        nav.event(self.behavior.kind, self.behavior.t_start, t, status, self.behavior.reason)
        return Status.SUCCESS if status == "success" else Status.FAILURE

    def _reset(self) -> None:
        self.started = False

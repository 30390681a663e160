"""The behaviour tree's control nodes: Nav2's sequencing, retries and round robin, hand-traced."""

from __future__ import annotations

from ducct.navigation.bt import (Condition, Fallback, Node, PipelineSequence, RateController, RecoveryNode,
                                 RoundRobin, Sequence, Status)
from ducct.navigation.navigator import CONTROLLER_RECOVERY_CODES


class Script(Node):
    """A leaf that returns the statuses of ``script`` in turn (its last one after that) and logs its ticks."""

    def __init__(self, name, script, log):
        super().__init__(name)
        self.script, self.log, self.i = list(script), log, 0

    def _tick(self, t):
        self.log.append(self.name)
        s = self.script[min(self.i, len(self.script) - 1)]
        self.i += 1
        return s


S, F, R = Status.SUCCESS, Status.FAILURE, Status.RUNNING


def test_recovery_node_retries_after_each_successful_recovery_then_fails():
    log = []
    node = RecoveryNode("r", Script("main", [F], log), Script("fix", [S], log), number_of_retries=2)
    assert node.tick(0.0) is F
    assert log == ["main", "fix", "main", "fix", "main"]  # 2 recoveries, 3 attempts, in one tick


def test_recovery_node_running_recovery_resumes_and_a_failed_recovery_fails():
    log = []
    node = RecoveryNode("r", Script("main", [F, S], log), Script("fix", [R, S], log), number_of_retries=1)
    assert node.tick(0.0) is R and log == ["main", "fix"]
    assert node.tick(0.1) is S and log == ["main", "fix", "fix", "main"]
    log.clear()
    node = RecoveryNode("r", Script("main", [F], log), Script("fix", [F], log), number_of_retries=5)
    assert node.tick(0.0) is F and log == ["main", "fix"]


def test_recovery_node_resets_its_count_on_success():
    log = []
    main = Script("main", [F, S, F, F], log)
    node = RecoveryNode("r", main, Script("fix", [S], log), number_of_retries=1)
    assert node.tick(0.0) is S  # F, fix, S
    assert node.tick(0.1) is F  # the count restarted: F, fix, F
    assert log == ["main", "fix", "main", "main", "fix", "main"]


def test_round_robin_takes_the_next_child_each_activation_and_skips_failures_within_a_tick():
    log = []
    a, b, c = Script("a", [S], log), Script("b", [F, S], log), Script("c", [S], log)
    rr = RoundRobin("rr", a, b, c)
    assert [rr.tick(0.0) for _ in range(3)] == [S, S, S]
    assert log == ["a", "b", "c", "a"]  # b failed: c ran in the same tick; then a again
    log.clear()
    assert rr.tick(0.0) is S and log == ["b"]
    rr.halt()  # RoundRobinNode::halt restarts at the first child
    log.clear()
    assert rr.tick(0.0) is S and log == ["a"]


def test_round_robin_fails_when_every_child_fails_in_a_row():
    log = []
    rr = RoundRobin("rr", Script("a", [F], log), Script("b", [F], log))
    assert rr.tick(0.0) is F and log == ["a", "b"]


def test_pipeline_sequence_reticks_earlier_children_and_goes_past_a_running_one():
    log = []
    pipe = PipelineSequence("p", Script("plan", [S, R, R], log), Script("follow", [R, R, S], log))
    assert pipe.tick(0.0) is R and log == ["plan", "follow"]
    assert pipe.tick(0.1) is R and log[2:] == ["plan", "follow"]  # plan RUNNING before follow: follow still ticks
    assert pipe.tick(0.2) is S and log[4:] == ["plan", "follow"]


def test_rate_controller_ticks_its_child_once_per_period():
    log = []
    rc = RateController("rc", Script("plan", [S], log), hz=1.0)
    ticks = [round(0.05 * k, 2) for k in range(45)]
    for t in ticks:
        rc.tick(t)
    assert len(log) == 3  # t = 0, 1.0, 2.0
    rc.halt()
    rc.tick(2.05)
    assert len(log) == 4  # a new activation ticks at once


def test_would_a_controller_recovery_help_gates_the_recovery():
    codes = {"follow_path": "none"}
    log = []
    cond = Condition("help", lambda: codes["follow_path"] in CONTROLLER_RECOVERY_CODES)
    node = RecoveryNode("r", Script("main", [F], log), Sequence("s", cond, Script("fix", [S], log)), 1)
    assert node.tick(0.0) is F and log == ["main"]  # no error code that a recovery helps: no recovery
    codes["follow_path"] = "patience_exceeded"
    log.clear()
    assert node.tick(0.1) is F and log == ["main", "fix", "main"]
    for code in ("failed_to_make_progress", "no_valid_control", "unknown"):
        codes["follow_path"] = code
        assert cond.tick(0.0) is S
    codes["follow_path"] = "invalid_path"
    assert cond.tick(0.0) is F


def test_sequence_and_fallback_resume_a_running_child():
    log = []
    seq = Sequence("s", Script("a", [S], log), Script("b", [R, S], log))
    assert seq.tick(0.0) is R and seq.tick(0.1) is S and log == ["a", "b", "b"]
    log.clear()
    fb = Fallback("f", Script("x", [F], log), Script("y", [R, S], log))
    assert fb.tick(0.0) is R and fb.tick(0.1) is S and log == ["x", "y", "y"]


def test_a_round_robin_under_a_recovery_node_runs_the_next_recovery_each_time():
    # Nav2's outer RecoveryNode(6) around [clear, spin, wait, backup]: after a recovery succeeds the
    # RecoveryNode halts its recovery child (ControlNode::haltChild), which halts only a RUNNING
    # node, so the RoundRobin keeps its place: clear, spin, wait, backup, clear, spin — not 6 x clear
    log = []
    kids = [Script(k, [S], log) for k in ("clear", "spin", "wait", "backup")]
    node = RecoveryNode("nav", Script("follow", [F], log), Sequence("", RoundRobin("rr", *kids)), number_of_retries=6)
    assert node.tick(0.0) is F
    assert [k for k in log if k != "follow"] == ["clear", "spin", "wait", "backup", "clear", "spin"]


def test_halting_a_running_round_robin_restarts_it_at_its_first_child():
    log = []
    rr = RoundRobin("rr", Script("a", [S], log), Script("b", [R], log), Script("c", [S], log))
    assert rr.tick(0.0) is S and rr.tick(0.1) is R  # a, then b runs
    rr.halt()  # RoundRobinNode::halt
    assert rr.tick(0.2) is S and log == ["a", "b", "a"]

"""A small behaviour tree with the control nodes of nav2_behavior_tree / BehaviorTree.CPP
that navigate_to_pose_w_replanning_and_recovery.xml uses, ticked once per control step.

Semantics as their ``tick()`` (navigation2 Jazzy, nav2_behavior_tree/plugins/control/):

- ``Sequence``: children in order; FAILURE fails it, RUNNING returns RUNNING and resumes
  there next tick (BT.CPP's Sequence with memory of the running child).
- ``Fallback``: children in order until one does not fail.
- ``PipelineSequence``: every tick re-ticks the children before the furthest one that has
  run; a RUNNING child before it lets the tick go on to the next child.
- ``RecoveryNode(n)``: child 0; on its failure child 1 (the recovery) and, if that
  succeeds, child 0 again, at most ``n`` recoveries; the retry count resets on success,
  on final failure and on halt.
- ``RoundRobin``: on each activation the next child after the last one that ran; a child's
  failure moves on to the next one in the same tick; SUCCESS when one succeeds, FAILURE
  when every child has failed in a row.
- Halting (BT.CPP's ``ControlNode::haltChild``) halts only a RUNNING child; a finished one is
  set back to IDLE and keeps its memory, so a RoundRobin that succeeded resumes at its next
  child when its parent RecoveryNode activates it again.
- ``RateController(hz)``: ticks its child on activation, then again once 1/hz has passed
  since the child last succeeded (or while it runs); otherwise RUNNING.
"""

from __future__ import annotations

import enum
from typing import Callable


class Status(enum.Enum):
    IDLE = "idle"
    RUNNING = "running"
    SUCCESS = "success"
    FAILURE = "failure"


class Node:
    """A tree node: ``tick(t) -> Status``; ``halt()`` resets it (and its children) to IDLE."""

    def __init__(self, name: str, children: tuple["Node", ...] = ()):
        self.name, self.children, self.status = name, list(children), Status.IDLE

    def tick(self, t: float) -> Status:
        self.status = self._tick(t)
        if self.status is not Status.RUNNING:
            self._reset()
        return self.status

    def _tick(self, t: float) -> Status:
        raise NotImplementedError

    def _reset(self) -> None:
        """Forget the node's own progress (called when it finishes or is halted)."""

    def halt(self) -> None:
        """BT.CPP's haltNode on a control node: its RUNNING children are halted, then it forgets its progress."""
        for child in self.children:
            halt_child(child)
        self._reset()
        self.status = Status.IDLE


def halt_child(child: Node) -> None:
    """BT.CPP's ControlNode::haltChild: only a RUNNING child is halted; any child goes back to IDLE.
    A child that has finished keeps its memory, e.g. a RoundRobin its next child."""
    if child.status is Status.RUNNING:
        child.halt()
    child.status = Status.IDLE


class Condition(Node):
    """A leaf that is SUCCESS when ``predicate()`` holds, else FAILURE."""

    def __init__(self, name: str, predicate: Callable[[], bool]):
        super().__init__(name)
        self.predicate = predicate

    def _tick(self, t: float) -> Status:
        return Status.SUCCESS if self.predicate() else Status.FAILURE


class Sequence(Node):
    def __init__(self, name: str, *children: Node):
        super().__init__(name, children)
        self.index = 0

    def _tick(self, t: float) -> Status:
        while self.index < len(self.children):
            status = self.children[self.index].tick(t)
            if status is not Status.SUCCESS:
                if status is Status.FAILURE:
                    self.halt_children()
                return status
            self.index += 1
        return Status.SUCCESS

    def halt_children(self) -> None:
        for child in self.children:
            halt_child(child)

    def _reset(self) -> None:
        self.index = 0


class Fallback(Node):
    def __init__(self, name: str, *children: Node):
        super().__init__(name, children)
        self.index = 0

    def _tick(self, t: float) -> Status:
        while self.index < len(self.children):
            status = self.children[self.index].tick(t)
            if status is not Status.FAILURE:
                return status
            self.index += 1
        return Status.FAILURE

    def _reset(self) -> None:
        self.index = 0


class PipelineSequence(Node):
    def __init__(self, name: str, *children: Node):
        super().__init__(name, children)
        self.last = 0

    def _tick(self, t: float) -> Status:
        for i, child in enumerate(self.children):
            status = child.tick(t)
            if status is Status.FAILURE:
                self.halt()
                return Status.FAILURE
            if status is Status.RUNNING and i >= self.last:
                self.last = i
                return Status.RUNNING
        self.halt()
        return Status.SUCCESS

    def _reset(self) -> None:
        self.last = 0


class RecoveryNode(Node):
    def __init__(self, name: str, main: Node, recovery: Node, number_of_retries: int):
        super().__init__(name, (main, recovery))
        self.number_of_retries = int(number_of_retries)
        self.index, self.retry_count = 0, 0

    def _tick(self, t: float) -> Status:
        main, recovery = self.children
        while self.retry_count <= self.number_of_retries:
            if self.index == 0:
                status = main.tick(t)
                if status is Status.SUCCESS:
                    halt_child(recovery)
                    return Status.SUCCESS
                if status is Status.RUNNING:
                    return Status.RUNNING
                if self.retry_count >= self.number_of_retries:
                    return Status.FAILURE
                halt_child(main)
                self.index = 1
            else:
                status = recovery.tick(t)
                if status is Status.RUNNING:
                    return Status.RUNNING
                if status is Status.FAILURE:
                    return Status.FAILURE
                halt_child(recovery)
                self.retry_count += 1
                self.index = 0
        return Status.FAILURE

    def _reset(self) -> None:
        self.index, self.retry_count = 0, 0


class RoundRobin(Node):
    def __init__(self, name: str, *children: Node):
        super().__init__(name, children)
        self.index, self.n_failed = 0, 0

    def _tick(self, t: float) -> Status:
        while self.n_failed < len(self.children):
            status = self.children[self.index].tick(t)
            if status is Status.RUNNING:
                return Status.RUNNING
            self.index = (self.index + 1) % len(self.children)
            if status is Status.SUCCESS:
                self.n_failed = 0
                return Status.SUCCESS
            self.n_failed += 1
        self.index, self.n_failed = 0, 0  # RoundRobinNode halts itself after all failed
        return Status.FAILURE

    def halt(self) -> None:
        # RoundRobinNode::halt resets the index; a plain finish (SUCCESS) keeps it, so the
        # next activation runs the next recovery
        super().halt()
        self.index = 0


class RateController(Node):
    def __init__(self, name: str, child: Node, hz: float):
        super().__init__(name, (child,))
        self.period = 1.0 / float(hz)
        self.start = 0.0

    def _tick(self, t: float) -> Status:
        # nav2 RateController::tick: an activation from IDLE restarts the clock and ticks the child
        # at once; then the child is ticked while it runs or once the period has passed since
        # the activation or its last success; otherwise RUNNING
        child = self.children[0]
        first = self.status is Status.IDLE
        if first:
            self.start = t
        if first or child.status is Status.RUNNING or t - self.start >= self.period - 1e-9:
            status = child.tick(t)
            if status is Status.SUCCESS:
                self.start = t
            return status
        return Status.RUNNING

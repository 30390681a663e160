"""Conformal-decision-theory control of the chance-constraint level (issue 14, §2).

Lekeufack et al. (ICRA 2024) control a scalar decision parameter online,
lambda_{t+1} = lambda_t + eta (epsilon - l_t), so that the long-run average of a bounded
loss l_t stays at or below epsilon. Here the loss is the near-collision event the robot
itself observes,

    l_t = 1[ some detected pedestrian is within l_robot + l_person of the estimated
             robot position ]                      (Detections and PoseBelief only),

and the parameter is theta = log(1 - sigma), the log of the rejection threshold the risk
critic applies to every P_hat_{k,t} (rollout k is rejected if any P_hat_{k,t} >
exp(theta)). The update is

    theta_{t+1} = min(theta_max, max(theta_min, theta_t + eta (epsilon - l_t))).

Why the threshold and not lambda_risk:
* it is the parameter the chance constraint P(C_t) <= 1 - sigma defines: a probability,
  in the units of the target epsilon;
* it acts monotonically: a lower threshold rejects a superset of rollouts, so "lower is
  safer" holds by construction (the CDT argument needs a safe direction), whereas
  lambda_risk trades risk against the other critics inside a soft-min, with no monotone
  effect on the collision rate and no probabilistic meaning;
* the paper's estimator reports risks orders of magnitude below the observed rate
  (docs/risk-models.md), so the useful range spans decades -- hence the log scale.

Guarantee (deterministic, any event sequence, including adversarial ones): summing the
update, while theta stays above theta_min (the floor is never hit),

    (1/n) sum_t l_t  <=  epsilon + (theta_1 - theta_{n+1}) / (eta n)

(the ceiling theta_max only lowers theta, so it keeps the inequality). The rate is thus
at most epsilon + O(1/n) *if theta stays bounded below*, which is the assumption of
CDT: there is a level theta_safe such that no event occurs while theta <= theta_safe
(for the last d steps, d the lag between a decision and the events it can cause). Then
theta_t >= theta_safe - eta (1 - epsilon) (d + 1) and

    (1/n) sum_t l_t  <=  epsilon + (theta_1 - theta_safe + eta (d + 1)) / (eta n).

What the assumption means here and where it fails: a low enough threshold rejects every
rollout with any predicted risk, and the planner then keeps the least-risk rollouts (or
brakes, ``mppi.all_rejected``); an event can still happen if even the least-risk motion
collides (a pedestrian walks into a stopped robot -- impassive pedestrians, docs/design.md §5),
or if the risk model reports zero risk for the motion that leads to it. The bound is
then the identity above with the realised theta_{n+1}, and ``summary`` reports both.
"""

from __future__ import annotations

import math

import numpy as np

from ducct.messages import Detections, PoseBelief


def near_collision(det: Detections, belief: PoseBelief, l_combined: float) -> bool:
    """The observed loss l_t: a detected pedestrian within l_combined of the belief mean."""
    pos = np.asarray(det.positions, dtype=float).reshape(-1, 2)
    if pos.shape[0] == 0:
        return False
    d = np.linalg.norm(pos - np.asarray(belief.mean, dtype=float)[:2], axis=1)
    return bool(d.min() < float(l_combined))


class ThresholdCdt:
    """Online control of the rejection threshold exp(theta) so the event rate stays <= epsilon."""

    def __init__(self, threshold0: float, epsilon: float, step_size: float,
                 threshold_min: float, threshold_max: float) -> None:
        if not 0.0 < epsilon < 1.0:
            raise ValueError(f"calibration.online.epsilon = {epsilon} must be in (0, 1)")
        if not step_size > 0.0:
            raise ValueError(f"calibration.online.cdt_step_size = {step_size} must be > 0")
        if not 0.0 < threshold_min < threshold_max < 1.0:
            raise ValueError(f"calibration.online: need 0 < threshold_min ({threshold_min}) < threshold_max "
                             f"({threshold_max}) < 1")
        self.epsilon, self.eta = float(epsilon), float(step_size)
        self.theta_min, self.theta_max = math.log(threshold_min), math.log(threshold_max)
        self.theta0 = min(self.theta_max, max(self.theta_min, math.log(float(threshold0))))
        self.theta = self.theta0
        self.n = 0
        self.n_events = 0
        self.theta_lo = self.theta_hi = self.theta
        self.floor_hits = 0

    @property
    def threshold(self) -> float:
        return math.exp(self.theta)

    def update(self, event: bool) -> float:
        """One step with the observed loss; returns the new threshold."""
        loss = 1.0 if event else 0.0
        raw = self.theta + self.eta * (self.epsilon - loss)
        if raw < self.theta_min:
            self.floor_hits += 1
        self.theta = min(self.theta_max, max(self.theta_min, raw))
        self.n += 1
        self.n_events += int(event)
        self.theta_lo, self.theta_hi = min(self.theta_lo, self.theta), max(self.theta_hi, self.theta)
        return self.threshold

    @property
    def rate(self) -> float:
        return self.n_events / self.n if self.n else float("nan")

    def bound(self) -> float:
        """epsilon + (theta_1 - theta_{n+1}) / (eta n): the realised bound on the rate (valid
        while the floor was never hit)."""
        if self.n == 0:
            return float("nan")
        return self.epsilon + (self.theta0 - self.theta) / (self.eta * self.n)

    def summary(self) -> dict:
        return {
            "online_event_rate": self.rate, "online_n_events": int(self.n_events),
            "online_epsilon": self.epsilon, "online_rate_bound": self.bound(),
            "online_threshold_final": self.threshold, "online_threshold_min": math.exp(self.theta_lo),
            "online_threshold_max": math.exp(self.theta_hi), "online_threshold_floor_hits": int(self.floor_hits),
        }

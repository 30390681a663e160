"""The collision-risk critic of the risk-aware controllers (paper Sec. IV-D).

Construction (all equivalent ways of configuring it):

* ``CRITICS["risk"](cfg)`` with ``cfg`` a ``RiskConfig`` or a mapping of its fields
  (an OmegaConf DictConfig works), as the controller does;
* ``CRITICS["risk"](weight=..., **params)`` with ``params`` ``RiskConfig`` fields
  (the generic critic factory: ``controller.critics.risk`` minus ``weight``);
* ``config=`` a RiskConfig / mapping to start from, plus keyword overrides.

``weight`` (lambda_risk of eq:risk_penalty), when given, overrides ``RiskConfig.weight``.
``generator``: a torch.Generator for estimator=mc (e.g. the controller's); else
``seed`` (int, default 0) seeds the critic's own generator, created on first use on
the batch's device. ``batch.extras["generator"]``, if set, takes precedence.
Unknown keys raise a ValueError naming them.

score(batch):
  * P_hat = estimate_risk(cfg, batch.states[:, 1:, :2], batch.robot_cov[1:], batch.inp.tube)
  * batch.risk = P_hat (K, T); constraint=reject (the paper): batch.reject |=
    (P_hat > threshold).any(1), threshold = 1 - sigma unless set online
    (``calibration/online=aci_cdt``)
  * returns weight * sum_t P_hat_{k,t} (K,), plus for constraint=cost (official
    DRA-MPPI's running cost 20000 * 1[P > 0.05] + 100 * P) constraint_cost * sum_t
    1[P_hat_{k,t} > threshold], nothing rejected
  * batch.extras["risk_stderr"] (K, T) for estimator=mc, batch.extras["risk_info"].

Without a tube (or with zero pedestrians) the risk is zero and nothing is rejected.
The robot covariance is what the controller put in ``batch.robot_cov``: the one-tube
``ducct.planning.tube.robot_position_cov(belief, u_prev, dt)`` for DUCCT, zeros for
DRA (whose disk kernel ignores it anyway).
"""

from __future__ import annotations

import torch

from ducct.planning.critics.base import Critic, RolloutBatch, register
from ducct.planning.risk import RiskConfig, estimate_risk


@register
class RiskCritic(Critic):
    name = "risk"

    def __init__(self, weight=None, config=None, seed: int = 0, generator: torch.Generator | None = None, **params):
        if weight is not None and not isinstance(weight, (int, float)):
            if config is not None:
                raise ValueError("critic risk: pass the RiskConfig either positionally or as config=, not both")
            config, weight = weight, None
        cfg = RiskConfig.from_any(config, **params)
        if weight is not None:
            cfg = RiskConfig.from_any(cfg, weight=float(weight))
        super().__init__(weight=cfg.weight)
        self.cfg = cfg
        self.params = dict(params)
        self.seed = int(seed)
        self.threshold = cfg.threshold  # 1 - sigma; online CDT (issue 14) moves it via Controller.set_risk_threshold
        self._gen: torch.Generator | None = generator

    def generator(self, device: torch.device) -> torch.Generator:
        if self._gen is None or self._gen.device != torch.device(device):
            self._gen = torch.Generator(device=device)
            self._gen.manual_seed(self.seed)
        return self._gen

    def score(self, batch: RolloutBatch) -> torch.Tensor:
        states = batch.states
        tube = batch.inp.tube if batch.inp is not None else None
        pos = states[:, 1:, :2]
        rc = batch.robot_cov[1:] if batch.robot_cov is not None else None
        gen = batch.extras.get("generator") if self.cfg.estimator == "mc" and self.cfg.model == "paper" else None
        if gen is None and self.cfg.estimator == "mc" and self.cfg.model == "paper":
            gen = self.generator(states.device)
        res = estimate_risk(self.cfg, pos, rc, tube, gen)
        risk = res.p
        batch.risk = risk
        over = risk > self.threshold  # (K, T)
        if res.stderr is not None:
            batch.extras["risk_stderr"] = res.stderr
        batch.extras["risk_info"] = res.info
        cost = self.weight * risk.sum(dim=1)
        if self.cfg.constraint == "cost":
            return cost + self.cfg.constraint_cost * over.sum(dim=1).to(cost.dtype)
        batch.reject = batch.reject | over.any(dim=1)
        return cost

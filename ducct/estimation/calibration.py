"""Calibration setups of paper tab:calib_setups (Sec. V-C-2).

Two independent knobs, each ``standard | under | over`` in the config groups
``calibration/localization`` and ``calibration/prediction``:

===============  ===============  ==================  =============
setup            alpha_1..5       Sigma_init          kappa_pred
===============  ===============  ==================  =============
standard         0.2              0.01                1.0
under(confident) 0.4              0.05                1.2
over(confident)  1e-3             1e-4                1.0
===============  ===============  ==================  =============

``alpha`` are the filter's odometry motion-model coefficients (variance coefficients,
Probabilistic Robotics table 5.6 / Nav2 AMCL), applied as alpha_i * alpha_scale_i
(``AmclConfig.alpha_scale``, the units mapping to the simulator's odometry noise); the
simulator's true odometry noise never changes with the setup. ``sigma_init`` is the diagonal of the initial covariance
of each prediction tube (position block in m^2, velocity block in (m/s)^2; a scalar
means sigma_init * I_4, a list of 4 the diagonal, a 4x4 nested list the full matrix).
``kappa_pred`` inflates each propagated tube covariance,
Sigma_{t+1} = kappa_pred (F Sigma_t F^T + Q) (docs/design.md §4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np


def _plain(x: Any) -> Any:
    """Nested lists/ListConfig -> plain nested lists (numbers pass through)."""
    if isinstance(x, (str, bytes)):
        return x
    if hasattr(x, "__iter__"):
        return [_plain(v) for v in x]
    return x


def _default_alpha() -> list[float]:
    return [0.2] * 5


@dataclass
class LocalizationCalibration:
    """alpha: [a1 rot<-rot, a2 rot<-trans, a3 trans<-trans, a4 trans<-rot, a5 omni]."""

    alpha: list[float] = field(default_factory=_default_alpha)

    def __post_init__(self) -> None:
        a = list(self.alpha) if not isinstance(self.alpha, (int, float)) else None
        if a is None or len(a) != 5:
            raise ValueError(
                f"calibration.localization.alpha must be a list of 5 floats, got {self.alpha!r}"
            )
        for i, v in enumerate(a):
            try:
                v = float(v)
            except (TypeError, ValueError):
                raise ValueError(
                    f"calibration.localization.alpha[{i}] = {a[i]!r} is not a number"
                ) from None
            if not math.isfinite(v) or v < 0.0:
                raise ValueError(
                    f"calibration.localization.alpha[{i}] (alpha{i + 1}) = {v} must be finite and >= 0"
                )
        self.alpha = [float(v) for v in a]


@dataclass
class PredictionCalibration:
    """sigma_init: float | list[4] | 4x4; kappa_pred: float > 0."""

    sigma_init: Any = 0.01
    kappa_pred: float = 1.0

    def __post_init__(self) -> None:
        try:
            k = float(self.kappa_pred)
        except (TypeError, ValueError):
            raise ValueError(
                f"calibration.prediction.kappa_pred = {self.kappa_pred!r} is not a number"
            ) from None
        if not math.isfinite(k) or k <= 0.0:
            raise ValueError(f"calibration.prediction.kappa_pred = {k} must be finite and > 0")
        self.kappa_pred = k
        self.sigma_init_matrix()  # validates

    def sigma_init_matrix(self, dim: int = 4) -> np.ndarray:
        """Sigma_init as a (dim, dim) SPD matrix; raises ValueError if it is not one."""
        s = self.sigma_init
        try:
            arr = np.asarray(_plain(s), dtype=float)
        except (TypeError, ValueError):
            raise ValueError(
                f"calibration.prediction.sigma_init = {s!r} is not a number, diagonal or matrix"
            ) from None
        if arr.ndim == 0:
            M = float(arr) * np.eye(dim)
        elif arr.ndim == 1 and arr.shape[0] == dim:
            M = np.diag(arr)
        elif arr.ndim == 2 and arr.shape == (dim, dim):
            M = arr
        else:
            raise ValueError(
                f"calibration.prediction.sigma_init has shape {arr.shape}; expected a scalar, ({dim},) or ({dim},{dim})"
            )
        if not np.all(np.isfinite(M)) or not np.allclose(M, M.T):
            raise ValueError("calibration.prediction.sigma_init must be a finite symmetric matrix")
        if np.linalg.eigvalsh(M).min() <= 0.0:
            raise ValueError(
                f"calibration.prediction.sigma_init = {s!r} is not positive definite"
            )
        return M

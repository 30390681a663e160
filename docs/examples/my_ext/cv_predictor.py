"""A predictor of the user's: constant velocity from the track, isotropic growing covariance."""

from dataclasses import dataclass

import numpy as np
import torch

from ducct.estimation.prediction import PredictorConfig
from ducct.messages import PredictionTube


@dataclass
class CvConfig(PredictorConfig):
    """Our predictor keys (prediction.T / dt set the horizon) plus this one's."""

    sigma0: float = 0.1  # [m] position std at t = 0
    sigma_rate: float = 0.3  # [m/s] growth of the std per second of horizon


class ConstantVelocityPredictor:
    Config = CvConfig

    def __init__(self, cfg: CvConfig, device):
        self.cfg, self.device = cfg, device
        self.scale = np.ones(cfg.T)  # an online calibrator's s_h, if one runs

    def predict(self, tracker) -> PredictionTube:
        ids, x, _ = tracker.arrays(confirmed_only=True)  # (N,), (N, 4) [x, y, vx, vy], (N, 4, 4)
        T, dt = int(self.cfg.T), float(self.cfg.dt)
        if len(ids) == 0:
            return PredictionTube.empty(T, self.device)
        t = dt * np.arange(1, T + 1)  # (T,)
        mean = x[:, None, :2] + x[:, None, 2:] * t[None, :, None]  # (N, T, 2)
        var = (self.cfg.sigma0 + self.cfg.sigma_rate * t) ** 2 * self.scale  # (T,)
        cov = np.broadcast_to(var[None, :, None, None] * np.eye(2), (len(ids), T, 2, 2))
        f32 = dict(dtype=torch.float32, device=self.device)
        return PredictionTube(ids=ids.copy(), current=torch.as_tensor(x[:, :2], **f32),
                              mean=torch.as_tensor(mean, **f32), cov=torch.as_tensor(cov.copy(), **f32))

    def set_cov_scale(self, scale):
        self.scale = np.ones(self.cfg.T) if scale is None else np.asarray(scale, float)

"""A critic of the user's: keep to the corridor's centre line."""

from dataclasses import dataclass

from ducct.planning.critics import Critic, CriticParams, RolloutBatch


@dataclass
class CentreLineParams(CriticParams):
    centre_y: float = 3.0  # [m] the line to keep to
    power: int = 2  # cost |y - centre_y|^power


class CentreLine(Critic):
    name = "centre_line"
    Params = CentreLineParams  # its keys and types are checked as ours are

    def score(self, batch: RolloutBatch):
        y = batch.states[:, 1:, 1]  # (K, T) rollout positions across the corridor
        return self.weight * (y - self.p.centre_y).abs().pow(self.p.power).mean(dim=1)  # (K,)

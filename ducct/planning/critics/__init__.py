"""Cost terms ("critics"), composed by name from ``controller.critics``."""

from ducct.planning.critics.base import CRITICS, Critic, CriticParams, RolloutBatch, make_params, register  # noqa: F401
from ducct.planning.critics import nav  # noqa: F401  (registers the Nav2-style critics)
from ducct.planning.critics import path  # noqa: F401  (registers the Nav2 path critics)
from ducct.planning.critics import risk  # noqa: F401,E402  (registers the risk critic)

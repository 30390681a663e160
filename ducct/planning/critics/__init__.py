"""Cost terms ("critics"), composed by name from ``controller.critics``."""

from ducct.planning.critics.base import CRITICS, Critic, RolloutBatch, register  # noqa: F401
from ducct.planning.critics import nav  # noqa: F401  (registers the Nav2-style critics)
from ducct.planning.critics import risk  # noqa: F401,E402  (registers the risk critic)

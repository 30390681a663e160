"""Cost terms ("critics"), composed by name from ``controller.critics`` (a critic of the
user's by its ``_target_`` there: :func:`critic_class`)."""

from ducct.planning.critics.base import (CRITICS, Critic, CriticParams, RolloutBatch, critic_class,  # noqa: F401
                                         make_params, register)
from ducct.planning.critics import nav  # noqa: F401  (registers the Nav2-style critics)
from ducct.planning.critics import path  # noqa: F401  (registers the Nav2 path critics)
from ducct.planning.critics import risk  # noqa: F401,E402  (registers the risk critic)

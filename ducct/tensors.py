"""numpy -> torch at the stack's boundaries (belief, detections, prediction tubes).

``torch.as_tensor(x, dtype=..., device=...)`` parses its arguments and infers the source
type on every call: a few microseconds each, several times a control cycle. Casting in
numpy and wrapping with ``torch.from_numpy`` does the same IEEE float32 rounding (the same
values, bitwise) at a fraction of the cost. As with ``torch.as_tensor``, an input that is
already a contiguous float32 array on the CPU is shared, not copied.
"""

from __future__ import annotations

import numpy as np
import torch


def float32_tensor(x, device: torch.device) -> torch.Tensor:
    """Array-like x as a float32 tensor on device (C-contiguous, the shape of x)."""
    t = torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32))
    return t if device.type == "cpu" else t.to(device)

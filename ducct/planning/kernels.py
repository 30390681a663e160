"""The controller's hot tensor kernels, optionally compiled (``controller.compile``).

A CPU control cycle spends most of its time in torch's per-op dispatch: dozens of
elementwise and reduction ops over (K, T) = (400, 40) tensors, each a few microseconds of
overhead around very little arithmetic. With ``controller.compile: true`` the kernels
wrapped here in ``Kernel`` are compiled by TorchInductor on first use (C++ on a CPU,
Triton on CUDA), which fuses each into one or a few loops. Each kernel is written once:
the same function runs eagerly when compiling is off.

- A compile failure (no C++ compiler, an unsupported platform) warns once and falls
  back to eager for the rest of the process.
- Compiled and eager results agree to float rounding (tests/planning/test_kernels.py,
  slow-marked: a cold compile);
  a compiled run is still reproducible, same config and seed giving identical logs.
- The first call of each kernel compiles it: seconds with a warm Inductor cache
  (``/tmp/torchinductor_$USER``), tens of seconds cold. A sweep's workers compile once
  each; ``ducct-bench --episodes`` reports the warm-up separately.
"""

from __future__ import annotations

import functools
import warnings
from typing import Callable

import numpy as np
import torch
from numba import njit

from ducct.nanops import tmax, tmin  # noqa: F401  (the passes' NaN-propagating min / max)

_BROKEN: list[str] = []  # the first compile failure's message: eager from then on


class Kernel:
    """``fn`` with a lazily built ``torch.compile`` twin: ``k(*args, compiled=True)`` runs
    the twin, ``k(*args)`` the plain function."""

    def __init__(self, fn: Callable, dynamic: bool | None = False):
        self.fn = fn
        self.dynamic = dynamic
        self._compiled: Callable | None = None
        functools.update_wrapper(self, fn)

    def __call__(self, *args, compiled: bool = False):
        if not compiled or _BROKEN:
            return self.fn(*args)
        if self._compiled is None:
            self._compiled = torch.compile(self.fn, dynamic=self.dynamic)
        try:
            return self._compiled(*args)
        except Exception as exc:  # noqa: BLE001 - any backend failure means: run eagerly
            _BROKEN.append(f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")
            warnings.warn(f"controller.compile: torch.compile failed ({_BROKEN[0]}); running eagerly", RuntimeWarning,
                          stacklevel=2)
            return self.fn(*args)


def kernel(fn: Callable | None = None, *, dynamic: bool | None = False):
    """Decorator: mark a pure tensor function as a compilable kernel. ``dynamic=False``
    (default): one compile per input shape (callers pad to few shapes, ``pad_rows``);
    None: torch.compile's automatic dynamic shapes."""
    if fn is None:
        return lambda f: Kernel(f, dynamic)
    return Kernel(fn, dynamic)


def pad_rows(x: torch.Tensor, multiple: int, fill: float) -> torch.Tensor:
    """(N, D) -> (ceil(N / multiple) * multiple, D), the new rows ``fill``: a compiled
    kernel then sees few distinct shapes (one compile per bucket, not per N)."""
    n = x.shape[0]
    m = max(multiple, -(-n // multiple) * multiple)
    if m == n:
        return x
    return torch.cat((x, x.new_full((m - n, x.shape[1]), fill)), dim=0)


def cpu_pass(x: torch.Tensor) -> bool:
    """Whether a float32 numba CPU pass may replace the torch ops on x: a CPU float32
    tensor, outside torch.compile's tracing (a compiled kernel keeps the torch ops)."""
    return x.device.type == "cpu" and x.dtype == torch.float32 and not torch.compiler.is_compiling()


# Scalar helpers of the CPU passes compiled by numba (costmap distances, grid coverage,
# the constraint overshoot): tmin / tmax (ducct/nanops.py, imported above) and the ones below.


@njit(inline="always")
def relu32(x):  # pragma: no cover - compiled
    """torch.relu's clamp_min(x, 0) on a float32: NaN and -0 pass through."""
    return np.float32(0.0) if x < np.float32(0.0) else x

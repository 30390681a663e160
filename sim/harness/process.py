"""Per-process settings of a run's worker: torch threads and glibc's heap policy.

A CPU control cycle allocates and frees tensors of 0.1-2 MB dozens of times (the risk
grid's FFT buffers, the (K, T) critic temporaries). glibc's default malloc serves
blocks above its dynamic mmap threshold with mmap and hands them back on free, and trims
the heap top back to the kernel whenever more than its trim threshold is free. Either way
the next allocation of that size touches fresh pages: one page fault per 4 KiB, which is
most of the time of a copy or an FFT on such a block. Fixing the mmap threshold at its
maximum (32 MiB) and never trimming keeps the freed blocks in the heap for reuse, as
jemalloc or tcmalloc would (PyTorch's CPU tuning guides preload those for this reason).
It changes no result, only where the memory comes from; the price is that a worker keeps
its peak heap until it exits. ``keep_freed_memory: false`` leaves glibc's defaults.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import platform

import torch

# mallopt parameters (glibc malloc.h)
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_MMAP_THRESHOLD_MAX = 32 * 1024 * 1024  # glibc's upper limit on 64-bit (4 * 1024 * 1024 * sizeof(long))
_TRIM_NEVER = 2**31 - 1  # mallopt takes an int

@functools.cache  # once per process: the policy is process-wide
def keep_freed_memory() -> bool:
    """Set glibc's heap to keep freed blocks (see the module docstring). Returns whether
    it took effect: False where the C library is not glibc (macOS, musl), a no-op."""
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return False
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
    return bool(libc.mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD_MAX)) and bool(libc.mallopt(_M_TRIM_THRESHOLD, _TRIM_NEVER))


def configure_worker(torch_threads: int, keep_freed: bool = True) -> None:
    """What every process that runs episodes sets first: torch's intra-op threads and,
    with ``keep_freed``, the heap policy (process-wide and one-way: once set it stays)."""
    torch.set_num_threads(torch_threads)
    if keep_freed:
        keep_freed_memory()

"""ducct.tensors.float32_tensor: torch.as_tensor(x, dtype=float32)'s values and aliasing."""

import numpy as np
import torch

from ducct.tensors import float32_tensor

CPU = torch.device("cpu")


def test_float32_tensor_equals_as_tensor_bitwise_and_copies_float64():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(18, 40, 2)) * 10.0 ** rng.uniform(-8, 8, (18, 1, 1))
    x[0, 0, 0], x[0, 0, 1] = np.nan, np.inf
    for a in (x, x[:, :, :1], np.broadcast_to(x[:1], x.shape), x[3, 5], [1.0, 2.5, -3.0]):
        got = float32_tensor(a, CPU)
        want = torch.as_tensor(np.array(a), dtype=torch.float32)
        assert got.dtype == torch.float32 and got.shape == want.shape and got.is_contiguous()
        assert torch.equal(torch.nan_to_num(got, nan=7.0), torch.nan_to_num(want, nan=7.0))
    t = float32_tensor(x, CPU)
    x[1, 1, 1] = 123.0  # a float64 input is copied: the tensor keeps its value
    assert float(t[1, 1, 1]) != 123.0


def test_float32_tensor_shares_a_contiguous_float32_array_as_as_tensor_does():
    a = np.arange(6, dtype=np.float32).reshape(3, 2)
    t, ref = float32_tensor(a, CPU), torch.as_tensor(a)
    a[0, 0] = 9.0
    assert float(t[0, 0]) == 9.0 and float(ref[0, 0]) == 9.0

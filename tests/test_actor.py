"""The float64 NumPy actor of learned policies (baselines/actor.py)."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
nn = torch.nn

from baselines.actor import _layers  # noqa: E402


def _forward(modules: list[object], x: np.ndarray) -> np.ndarray:
    y = x
    for layer in _layers(modules):
        y = layer(y)
    return y


def test_layers_equal_torch_in_float64_and_are_batch_invariant() -> None:
    torch.manual_seed(0)
    modules = [
        nn.Linear(7, 16),
        nn.Tanh(),
        nn.Sequential(nn.Linear(16, 16), nn.ReLU()),
        nn.Identity(),
        nn.Linear(16, 8),
        nn.LeakyReLU(0.1),
        nn.Linear(8, 3),
        nn.Hardtanh(-0.3, 0.3),
    ]
    x = np.random.default_rng(1).standard_normal((37, 7)) * 2.0
    got = _forward(modules, x)
    with torch.no_grad():
        want = nn.Sequential(*modules).double()(torch.as_tensor(x)).numpy()
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)
    assert np.abs(got).max() == 0.3  # the Hardtanh clipped some outputs
    for i in range(len(x)):  # one row (1-D), or a slice starting anywhere: the same bits
        np.testing.assert_array_equal(_forward(modules, x[i]), got[i])
        np.testing.assert_array_equal(_forward(modules, x[i : i + 5]), got[i : i + 5])


def test_unsupported_networks_are_named() -> None:
    with pytest.raises(NotImplementedError, match="ELU"):
        _layers([nn.Linear(3, 3), nn.ELU()])
    with pytest.raises(NotImplementedError, match="not directly after a Linear"):
        _layers([nn.Linear(3, 3), nn.Tanh(), nn.Tanh()])
    with pytest.raises(NotImplementedError, match="without Linear"):
        _layers([nn.Identity()])

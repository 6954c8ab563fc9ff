"""The deterministic action of a trained SB3 policy, evaluated in float64 NumPy.

Evaluation needs a policy's action for an observation to be the same bits whatever
the batch it arrives in and whatever torch build is installed. Torch's float32
matrix products are neither: their kernels (and so the order of the sums) change
with the number of rows and with the CPU and torch version, and a closed-loop flight
amplifies a 1e-7 difference in an action into a different crash or not (made on
another CPU and torch build, the shipped report's per-draw RMS differed here by up to
15 %; session 22, ``docs/envs.md``). Here each row goes through each layer as its own
vector-matrix product, which NumPy computes with the same routine for any number of
rows, so env ``i``'s actions do not depend on how many envs are evaluated beside it.
(They may still differ between CPUs and NumPy builds, whose BLAS kernels differ.)

Supported: PPO/A2C ``ActorCriticPolicy`` and SAC actors whose features extractor
flattens a Box observation and whose networks are ``Linear`` layers, each followed by
at most one ``Tanh``, ``ReLU``, ``LeakyReLU`` or ``Hardtanh`` (``Identity`` is skipped). Anything
else raises :class:`NotImplementedError` naming the module.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

Activation = Callable[[np.ndarray], np.ndarray]


def _relu(x: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0)


def _leaky(slope: float) -> Activation:
    return lambda x: np.where(x >= 0.0, x, slope * x)


def _clip(lo: float, hi: float) -> Activation:
    return lambda x: np.clip(x, lo, hi)


def _flat(modules: list[Any]) -> list[Any]:
    """`modules` with nested ``Sequential`` containers opened."""
    import torch.nn as nn

    out: list[Any] = []
    for m in modules:
        out.extend(_flat(list(m)) if isinstance(m, nn.Sequential) else [m])
    return out


@dataclass(frozen=True)
class Layer:
    """y = act(W x + b) with W (out, in) and b (out,) in float64."""

    weight: np.ndarray
    bias: np.ndarray
    activation: Activation | None

    def __call__(self, x: np.ndarray) -> np.ndarray:
        # Each row as its own (1, in) @ (in, out) product: NumPy runs one such product
        # per row with the same routine and sizes, whatever the number of rows. (One
        # (rows, in) @ (in, out) product would let BLAS pick its kernel, and so the
        # order of the sums, by the number of rows.)
        y = (x[..., None, :] @ self.weight.T)[..., 0, :] + self.bias
        return y if self.activation is None else self.activation(y)


@dataclass(frozen=True)
class Actor:
    """The deterministic action of an SB3 policy as float64 layers, then the
    policy's own output map (tanh squash and rescale, or clip to the action box)."""

    layers: tuple[Layer, ...]
    squash: bool
    low: np.ndarray
    high: np.ndarray

    @classmethod
    def from_policy(cls, policy: Any) -> Actor:
        """Read the weights of an SB3 ``ActorCriticPolicy`` (PPO, A2C) or of an
        off-policy actor (SAC's ``policy.actor``: ``latent_pi`` then ``mu``)."""
        space = policy.action_space
        if hasattr(policy, "mlp_extractor") and hasattr(policy, "action_net"):
            extractor = policy.pi_features_extractor
            modules = [*policy.mlp_extractor.policy_net, policy.action_net]
            squash = bool(policy.squash_output)
        elif hasattr(policy, "actor") and hasattr(policy.actor, "mu"):
            actor = policy.actor
            extractor = actor.features_extractor
            modules = [*actor.latent_pi, actor.mu]  # (with gSDE, mu is Linear + Hardtanh)
            squash = True  # SAC's deterministic action is tanh(mu), then rescaled
        else:
            raise NotImplementedError(f"policy class {type(policy).__name__}")
        if type(extractor).__name__ != "FlattenExtractor":
            raise NotImplementedError(f"features extractor {type(extractor).__name__}")
        return cls(
            _layers(modules),
            squash,
            np.asarray(space.low, np.float64),
            np.asarray(space.high, np.float64),
        )

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Actions (..., n_actions) for network inputs `x` (..., n_obs), float64."""
        y = np.asarray(x, np.float64)
        for layer in self.layers:
            y = layer(y)
        if self.squash:  # SB3's unscale_action of tanh's [-1, 1]
            return self.low + 0.5 * (np.tanh(y) + 1.0) * (self.high - self.low)
        return np.clip(y, self.low, self.high)


def _layers(modules: list[Any]) -> tuple[Layer, ...]:
    """Linear modules, each with the activations that follow it folded in."""
    import torch.nn as nn

    layers: list[Layer] = []
    for m in _flat(modules):
        if isinstance(m, nn.Linear):
            w = m.weight.detach().cpu().double().numpy().copy()
            b = m.bias.detach().cpu().double().numpy().copy() if m.bias is not None else np.zeros(w.shape[0])
            layers.append(Layer(w, b, None))
            continue
        act: Activation | None
        if isinstance(m, nn.Identity):
            continue
        if isinstance(m, nn.Tanh):
            act = np.tanh
        elif isinstance(m, nn.ReLU):
            act = _relu
        elif isinstance(m, nn.LeakyReLU):
            act = _leaky(float(m.negative_slope))
        elif isinstance(m, nn.Hardtanh):
            act = _clip(float(m.min_val), float(m.max_val))
        else:
            raise NotImplementedError(f"network module {type(m).__name__}")
        if not layers or layers[-1].activation is not None:
            raise NotImplementedError(f"activation {type(m).__name__} not directly after a Linear layer")
        last = layers[-1]
        layers[-1] = Layer(last.weight, last.bias, act)
    if not layers:
        raise NotImplementedError("a network without Linear layers")
    return tuple(layers)

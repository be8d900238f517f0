"""Linear, MLP and LSTM policies in numpy, evaluated for K candidates in one call.

Parameters are one flat vector (P,) per candidate; ``bind(params (K, P))`` unflattens a batch
once into per-layer arrays, and the bound network maps observations (K, obs_dim) to raw
outputs (K, out_dim). An :class:`ActionHead` turns raw outputs into env actions: Box actions
are squashed to the bounds (by tanh, or clipped: ``clip`` keeps output 0 at action 0 when 0 is
inside the bounds, so zero parameters mean "do nothing"), Discrete actions are the argmax of
the logits.

>>> p = make_policy("mlp", obs_dim=3, out_dim=1, hidden=[16])
>>> net = p.bind(np.zeros((2, p.n_params)))
>>> net(np.ones((2, 3))).shape
(2, 1)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from exarl.errors import shown


@dataclass(frozen=True)
class Layout:
    """Named blocks of the flat parameter vector: name -> (start, shape)."""

    blocks: tuple[tuple[str, tuple[int, ...]], ...]

    @property
    def size(self) -> int:
        return sum(math.prod(shape) for _, shape in self.blocks)

    def unflatten(self, params: np.ndarray) -> dict[str, np.ndarray]:
        """params (K, P) -> {name: (K, *shape)} (copies into contiguous arrays once)."""
        out, start = {}, 0
        for name, shape in self.blocks:
            n = math.prod(shape)
            out[name] = np.ascontiguousarray(params[:, start:start + n]).reshape(len(params), *shape)
            start += n
        return out

    def init(self, rng: np.random.Generator, zero: tuple[str, ...] = ()) -> np.ndarray:
        """Random flat parameters: weights ~ N(0, 1/fan_in), biases and the blocks in ``zero`` 0."""
        parts = []
        for name, shape in self.blocks:
            if name.startswith("b") or name in zero:
                parts.append(np.zeros(math.prod(shape)))
            else:
                parts.append(rng.standard_normal(math.prod(shape)) / np.sqrt(shape[-1]))
        return np.concatenate(parts)


def _affine(w: np.ndarray, x: np.ndarray, b: np.ndarray | None) -> np.ndarray:
    """Per-candidate w (K, out, in) @ x (K, in) (+ b (K, out))."""
    y = np.matmul(w, x[:, :, None])[:, :, 0]
    return y if b is None else y + b


def _tanh(x: np.ndarray) -> np.ndarray:
    return np.tanh(x, out=x)


def _relu(x: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0, out=x)


ACTIVATIONS = {"tanh": _tanh, "relu": _relu}
"""Hidden activations, applied in place."""


class _Dense:
    """One affine layer of K candidates, y = w x + b, into a buffer of its own (K, out).

    The same arithmetic as ``np.matmul(w, x[:, :, None])[:, :, 0] + b`` (hence the same bits),
    without allocating per step: the returned array is overwritten by the next call.
    """

    def __init__(self, w: np.ndarray, b: np.ndarray | None, activation=None):
        self.w, self.b, self.activation = w, b, activation
        self.out = np.empty(w.shape[:2])
        self._out3 = self.out[:, :, None]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        np.matmul(self.w, x[:, :, None], out=self._out3)
        if self.b is not None:
            np.add(self.out, self.b, out=self.out)
        return self.out if self.activation is None else self.activation(self.out)


class Policy:
    """A parameter layout plus a forward rule; ``bind`` fixes K candidates' parameters."""

    kind: str

    def __init__(self, obs_dim: int, out_dim: int, layout: Layout, output_blocks: tuple[str, ...]):
        self.obs_dim, self.out_dim, self.layout = obs_dim, out_dim, layout
        self.output_blocks = output_blocks
        """Names of the output layer's blocks: zero there means output 0 whatever the input."""

    @property
    def n_params(self) -> int:
        return self.layout.size

    def initial_params(self, init: str, rng: np.random.Generator) -> np.ndarray:
        """(P,) starting parameters: ``zero``, ``random`` (weights N(0, 1/fan_in), biases 0) or
        ``random-output0`` (random, with a zero output layer: the policy starts at output 0)."""
        if init == "zero":
            return np.zeros(self.n_params)
        return self.layout.init(rng, self.output_blocks if init == "random-output0" else ())

    def spec(self) -> dict:
        """What it takes to rebuild this policy (saved with policy.npz)."""
        raise NotImplementedError

    def bind(self, params: np.ndarray) -> BoundNetwork:
        params = np.atleast_2d(np.asarray(params, dtype=np.float64))
        if params.shape[1] != self.n_params:
            raise ValueError(f"{self.kind} policy has {self.n_params} parameters, got {params.shape[1]}")
        return BoundNetwork(self, self.prepare(self.layout.unflatten(params)), len(params))

    def prepare(self, weights: dict[str, np.ndarray]):
        """What :meth:`step` works on, built once per bind from the unflattened weights."""
        return weights

    def initial_state(self, k: int) -> tuple:
        return ()

    def step(self, prepared, obs: np.ndarray, state: tuple) -> tuple[np.ndarray, tuple]:
        """Outputs (K, out_dim) for observations (K, obs_dim), and the next recurrent state."""
        raise NotImplementedError


class BoundNetwork:
    """K candidates' networks with their recurrent state; call on obs (K, obs_dim).

    The outputs (K, out_dim) live in a buffer the next call overwrites: use them (or copy them)
    before stepping again.
    """

    def __init__(self, policy: Policy, prepared, k: int):
        self.policy, self.prepared, self.k = policy, prepared, k
        self.reset()

    def reset(self) -> None:
        """Start a new rollout: clears recurrent state."""
        self.state = self.policy.initial_state(self.k)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        out, self.state = self.policy.step(self.prepared, obs, self.state)
        return out


class Linear(Policy):
    kind = "linear"

    def __init__(self, obs_dim: int, out_dim: int, bias: bool = False):
        blocks = [("w", (out_dim, obs_dim))] + ([("b", (out_dim,))] if bias else [])
        super().__init__(obs_dim, out_dim, Layout(tuple(blocks)), tuple(name for name, _ in blocks))
        self.bias = bias

    def spec(self) -> dict:
        return {"kind": self.kind, "bias": self.bias}

    def prepare(self, weights):
        return _Dense(weights["w"], weights.get("b"))

    def step(self, layer, obs, state):
        return layer(obs), state


class MLP(Policy):
    kind = "mlp"

    def __init__(self, obs_dim: int, out_dim: int, hidden: list[int], activation: str = "tanh", bias: bool = True):
        sizes = [obs_dim, *hidden, out_dim]
        blocks = []
        for i, (n_in, n_out) in enumerate(zip(sizes, sizes[1:])):
            blocks.append((f"w{i}", (n_out, n_in)))
            if bias:
                blocks.append((f"b{i}", (n_out,)))
        last = len(hidden)
        super().__init__(obs_dim, out_dim, Layout(tuple(blocks)), (f"w{last}", f"b{last}")[:1 + bias])
        self.hidden, self.activation, self.bias = list(hidden), activation, bias

    def spec(self) -> dict:
        return {"kind": self.kind, "hidden": self.hidden, "activation": self.activation, "bias": self.bias}

    def prepare(self, weights):
        last, act = len(self.hidden), ACTIVATIONS[self.activation]
        return [_Dense(weights[f"w{i}"], weights.get(f"b{i}"), act if i < last else None) for i in range(last + 1)]

    def step(self, layers, obs, state):
        x = obs
        for layer in layers:
            x = layer(x)
        return x, state


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * x))


class LSTM(Policy):
    """Stacked LSTM layers (gates i, f, g, o) and a linear output head."""

    kind = "lstm"

    def __init__(self, obs_dim: int, out_dim: int, hidden: list[int], bias: bool = True):
        blocks = []
        n_in = obs_dim
        for i, h in enumerate(hidden):
            blocks += [(f"w{i}", (4 * h, n_in)), (f"u{i}", (4 * h, h))]
            if bias:
                blocks.append((f"b{i}", (4 * h,)))
            n_in = h
        blocks.append(("w_out", (out_dim, n_in)))
        if bias:
            blocks.append(("b_out", (out_dim,)))
        super().__init__(obs_dim, out_dim, Layout(tuple(blocks)), ("w_out", "b_out")[:1 + bias])
        self.hidden, self.bias = list(hidden), bias

    def spec(self) -> dict:
        return {"kind": self.kind, "hidden": self.hidden, "bias": self.bias}

    def initial_state(self, k: int) -> tuple:
        return tuple((np.zeros((k, h)), np.zeros((k, h))) for h in self.hidden)

    def step(self, weights, obs, state):
        x, new_state = obs, []
        for i, (h_prev, c_prev) in enumerate(state):
            gates = _affine(weights[f"w{i}"], x, weights.get(f"b{i}")) + _affine(weights[f"u{i}"], h_prev, None)
            i_g, f_g, g_g, o_g = np.split(gates, 4, axis=1)
            c = _sigmoid(f_g) * c_prev + _sigmoid(i_g) * np.tanh(g_g)
            x = _sigmoid(o_g) * np.tanh(c)
            new_state.append((x, c))
        return _affine(weights["w_out"], x, weights.get("b_out")), tuple(new_state)


def make_policy(kind: str, obs_dim: int, out_dim: int, hidden=(16,), activation: str = "tanh",
                bias: bool = True) -> Policy:
    """Build a policy by name ('linear', 'mlp', 'lstm')."""
    if kind == "linear":
        return Linear(obs_dim, out_dim, bias=bias)
    if kind == "mlp":
        return MLP(obs_dim, out_dim, list(hidden), activation=activation, bias=bias)
    if kind == "lstm":
        return LSTM(obs_dim, out_dim, list(hidden), bias=bias)
    raise ValueError(f"unknown policy kind {kind!r}: choose {', '.join(KINDS)}")


KINDS = ("linear", "mlp", "lstm")
"""The policies :func:`make_policy` builds."""


SQUASHES = ("tanh", "clip")
"""How a Box head maps raw outputs to the bounds: ``tanh`` (output 0 is the middle of the box)
or ``clip`` (the output itself, clipped to the box: output 0 is action 0 when the box holds it,
as in Mania et al.'s linear ARS policies)."""


class ActionHead:
    """Raw network outputs (K, out_dim) -> env actions, for a Box or a Discrete action space."""

    def __init__(self, space: gym.Space, squash: str = "tanh"):
        if squash not in SQUASHES:
            raise ValueError(f"unknown squash {squash!r}: choose {' or '.join(SQUASHES)}")
        self.squash = squash
        if isinstance(space, gym.spaces.Discrete):
            self.discrete, self.out_dim, self.start = True, int(space.n), int(space.start)
        elif isinstance(space, gym.spaces.Box) and len(space.shape) == 1:
            self.discrete, self.out_dim = False, int(space.shape[0])
            low, high = space.low.astype(np.float64), space.high.astype(np.float64)
            if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
                low, high = np.where(np.isfinite(low), low, -1.0), np.where(np.isfinite(high), high, 1.0)
            self.low, self.high = low, high
            self.center, self.half = (high + low) / 2, (high - low) / 2
            self.dtype = space.dtype
        else:
            raise TypeError(f"unsupported action space {space}: need Discrete or a flat Box")

    def __call__(self, raw: np.ndarray) -> np.ndarray:
        if self.discrete:
            return raw.argmax(axis=1) + self.start
        if self.squash == "clip":
            return np.clip(raw, self.low, self.high).astype(self.dtype, copy=False)
        action = np.tanh(raw)  # center + half * tanh(raw), computed in place
        np.multiply(self.half, action, out=action)
        np.add(self.center, action, out=action)
        return action.astype(self.dtype, copy=False)

    def spec(self) -> dict:
        if self.discrete:
            return {"discrete": True, "n": self.out_dim, "start": self.start}
        return {"discrete": False, "low": self.low.tolist(), "high": self.high.tolist(),
                "dtype": str(np.dtype(self.dtype)), "squash": self.squash}

    @classmethod
    def from_spec(cls, spec: dict) -> ActionHead:
        if spec["discrete"]:
            return cls(gym.spaces.Discrete(spec["n"], start=spec.get("start", 0)))
        dtype = np.dtype(spec.get("dtype", "float32"))
        box = gym.spaces.Box(np.array(spec["low"], dtype=dtype), np.array(spec["high"], dtype=dtype), dtype=dtype)
        return cls(box, spec.get("squash", "tanh"))


MAX_HIDDEN_WEIGHTS = 100_000_000
"""Upper bound of the weights between hidden layers (8 bytes each, per candidate)."""


# Every field's docstring documents its key (its first paragraph is the key's row in README.md's
# configuration table, :func:`exarl.config.config_table`).
@dataclass
class PolicyConfig:
    """The policy's settings: the ``[policy]`` section."""

    kind: str = "linear"
    """`linear`, `mlp` or `lstm`"""
    hidden: list[int] = field(default_factory=lambda: [16])
    """hidden layer sizes (mlp) or LSTM layer sizes (lstm); ignored by linear"""
    activation: str = "tanh"
    """hidden activation of mlp: `tanh` or `relu`"""
    bias: bool = True
    """whether layers have a bias (the linear policy of Mania et al. has none)"""
    squash: str = "tanh"
    """Box actions: `tanh` squashes outputs into the bounds (output 0 = the middle), `clip` clips
    them (output 0 = action 0 when the bounds hold it: zero parameters do nothing)"""

    def problems(self) -> list[tuple[bool, str]]:
        """``(is wrong, message)`` of every check of these settings."""
        deep = self.kind in ("mlp", "lstm")
        weights = sum(x * y for x, y in zip(self.hidden, self.hidden[1:])) if deep else 0
        return [
            (self.kind not in KINDS, f"policy.kind = {self.kind!r} must be linear, mlp or lstm"),
            (self.squash not in SQUASHES, f"policy.squash = {self.squash!r} must be one of {', '.join(SQUASHES)}"),
            (self.activation not in ACTIVATIONS,
             f"policy.activation = {self.activation!r} must be {' or '.join(ACTIVATIONS)}"),
            (deep and (not self.hidden or min(self.hidden) < 1),
             f"policy.hidden = {shown(self.hidden)} must be a non-empty list of positive sizes"),
            (deep and weights > MAX_HIDDEN_WEIGHTS,
             f"policy.hidden = {shown(self.hidden)} has {weights:,} weights between hidden layers: "
             f"at most {MAX_HIDDEN_WEIGHTS:,}"),
        ]

    def build(self, obs_space: gym.Space, action_space: gym.Space) -> tuple[Policy, ActionHead]:
        """The policy these settings describe for these spaces, and the head mapping its outputs to actions."""
        head = ActionHead(action_space, self.squash)
        return make_policy(self.kind, obs_space.shape[0], head.out_dim, self.hidden, self.activation, self.bias), head

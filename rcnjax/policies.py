"""The architecture zoo (paper sections 4 and 7) behind one carry interface.

Every policy is a `flax.linen.Module` with `initial_carry(batch_shape)` and `__call__(carry, obs) -> (carry,
action)`. Feed-forward policies carry an empty tuple, so a rollout has one code path for every architecture.

The recurrent cells are written here rather than taken from `flax.linen` because Flax's cells always add biases
to some of their affine maps, and the paper removes every bias (section 4) and ablates adding them (Figure 4).
"""

from __future__ import annotations

from typing import Any

import flax.linen as nn
import jax
import jax.numpy as jnp

from rcnjax.names import ACTION_BOUNDS, ARCH_NAMES, DEFAULT_HIDDEN_SIZE, GATES


UNBOUNDED = "none"
"""The `action_bound` of a value function (PPO's critic): its raw output, unbounded."""


def _recurrent(features: int) -> nn.Dense:
    """The hidden-to-hidden map; it never has a bias (the input map holds the gate's one bias)."""
    return nn.Dense(features, use_bias=False, name="recurrent")


class Policy(nn.Module):
    """Shared fields and the bounding of raw outputs to the env's action range."""

    action_size: int
    hidden_size: int
    use_bias: bool = False
    action_low: tuple[float, ...] | None = None  # None: [-1, 1] for every action
    action_high: tuple[float, ...] | None = None
    action_bound: str = "tanh"  # "tanh" squashes into the range, "clip" clips to it (the paper's code)
    output_tanh: bool = False  # MLP and SCN: tanh on the output layer (the nonlinear branch), as the paper's code
    gates: str = "standard"  # GRU and LSTM: "standard" or "original" (the paper's code); ignored by the rest
    observation_size: int | None = None  # TCN: the width of its window of observations; ignored by the rest

    def action_range(self) -> tuple[Any, Any]:
        """(low, high) of the actions: the env's per-action bounds, or [-1, 1]."""
        if self.action_low is None:
            return -1.0, 1.0
        return jnp.asarray(self.action_low), jnp.asarray(self.action_high)

    def initial_carry(self, batch_shape: tuple[int, ...] = ()) -> Any:
        """The carry at the start of an episode; an empty tuple for feed-forward policies."""
        return ()

    def dense(self, features: int, name: str | None = None) -> nn.Dense:
        return nn.Dense(features, use_bias=self.use_bias, name=name)

    def output(self, name: str | None = None) -> nn.Dense:
        """A map onto the actions. It starts at zero, so the first policy is still and far from saturating
        the action bound: with normalised inputs a randomly initialised linear module otherwise starts
        bang-bang, where small ES perturbations change nothing (measured: 5-10x slower on inverted_pendulum).
        """
        return nn.Dense(self.action_size, use_bias=self.use_bias, kernel_init=nn.initializers.zeros, name=name)

    def branch_output(self, x: jax.Array) -> jax.Array:
        """The output layer of a feed-forward branch, with the original code's tanh where `output_tanh`."""
        out = self.output()(x)
        return jnp.tanh(out) if self.output_tanh else out

    def bound(self, raw: jax.Array) -> jax.Array:
        if self.action_bound == UNBOUNDED:
            return raw
        low, high = self.action_range()
        if self.action_bound == "clip":
            return jnp.clip(raw, low, high)
        return low + 0.5 * (jnp.tanh(raw) + 1.0) * (high - low)


class MLP(Policy):
    """MLP-64 (OpenAI's ES baseline): two tanh hidden layers."""

    @nn.compact
    def __call__(self, carry, obs):
        x = jnp.tanh(self.dense(self.hidden_size)(obs))
        x = jnp.tanh(self.dense(self.hidden_size)(x))
        return carry, self.bound(self.branch_output(x))


class SCN(Policy):
    """SCN-16 (Srouji et al. 2018): a linear module plus a tanh MLP with two hidden layers, outputs summed."""

    @nn.compact
    def __call__(self, carry, obs):
        linear = self.output("linear")(obs)
        x = jnp.tanh(self.dense(self.hidden_size)(obs))
        x = jnp.tanh(self.dense(self.hidden_size)(x))
        return carry, self.bound(linear + self.branch_output(x))


class RNN(Policy):
    """RNN-32: h' = tanh(W_h h + W_x x + b_h), action = W_o h' + b_o (paper section 7.1)."""

    def initial_carry(self, batch_shape=()):
        return jnp.zeros((*batch_shape, self.hidden_size))

    def rnn_output(self, h, obs):
        h = jnp.tanh(self.dense(self.hidden_size, name="input")(obs) + _recurrent(self.hidden_size)(h))
        return h, self.output("readout")(h)

    @nn.compact
    def __call__(self, carry, obs):
        carry, out = self.rnn_output(carry, obs)
        return carry, self.bound(out)


class RCN(RNN):
    """RCN-32, the paper's model (section 4): a linear module plus RNN-32, outputs summed."""

    @nn.compact
    def __call__(self, carry, obs):
        carry, out = self.rnn_output(carry, obs)
        return carry, self.bound(self.output("linear")(obs) + out)


class GRU(Policy):
    """GRU-32. Standard gates (Cho et al. 2014): update z, reset r, candidate from r * (W h).

    `gates="original"` restores the paper's code (vliu15/rcn at 933a7db: `config.py`'s `gru_params` sets
    `gate_activation: np.tanh`; `models/gru.py`, `GatedRecurrentUnit.predict`): u = tanh(W_u x + U_u h),
    r = tanh(W_r x + U_r h), h = u * h + (1 - u) * tanh(W x + U (r * h)). From an all-zero start its gates are 0,
    where sigmoid gates start at 0.5.
    """

    def initial_carry(self, batch_shape=()):
        return jnp.zeros((*batch_shape, self.hidden_size))

    @nn.compact
    def __call__(self, carry, obs):
        size = self.hidden_size
        x_z, x_r, x_n = jnp.split(self.dense(3 * size, name="input")(obs), 3, axis=-1)
        if self.gates == "original":
            h_z, h_r = jnp.split(_recurrent(2 * size)(carry), 2, axis=-1)
            z, r = jnp.tanh(x_z + h_z), jnp.tanh(x_r + h_r)
            n = jnp.tanh(x_n + nn.Dense(size, use_bias=False, name="candidate")(r * carry))
        else:
            h_z, h_r, h_n = jnp.split(_recurrent(3 * size)(carry), 3, axis=-1)
            z = nn.sigmoid(x_z + h_z)
            r = nn.sigmoid(x_r + h_r)
            n = jnp.tanh(x_n + r * h_n)
        h = z * carry + (1.0 - z) * n
        return h, self.bound(self.output("readout")(h))


class LSTM(Policy):
    """LSTM-32. Standard gates (Hochreiter and Schmidhuber 1997): sigmoid gates, tanh candidate, h = o * tanh(c).

    `gates="original"` restores the paper's code (vliu15/rcn at 933a7db: `config.py` sets `gate_activation:
    np.tanh` and the candidate's `cell_activation` to the sigmoid; `models/lstm.py`, `LongShortTermMemory.predict`):
    f, i, o = tanh(...), c = f * c + i * sigmoid(W_c x + U_c h + b_c), h = o * tanh(c). From an all-zero start
    every gate is 0, so c and h stay 0 and a perturbation reaches the action only at third order in sigma.
    """

    def initial_carry(self, batch_shape=()):
        zeros = jnp.zeros((*batch_shape, self.hidden_size))
        return (zeros, zeros)  # (cell c, hidden h)

    @nn.compact
    def __call__(self, carry, obs):
        c, h = carry
        pre = self.dense(4 * self.hidden_size, name="input")(obs) + _recurrent(4 * self.hidden_size)(h)
        i, f, g, o = jnp.split(pre, 4, axis=-1)
        if self.gates == "original":
            i, f, g, o = jnp.tanh(i), jnp.tanh(f), nn.sigmoid(g), jnp.tanh(o)
        else:
            i, f, g, o = nn.sigmoid(i), nn.sigmoid(f), jnp.tanh(g), nn.sigmoid(o)
        c = f * c + i * g
        h = o * jnp.tanh(c)
        return (c, h), self.bound(self.output("readout")(h))


TCN_DILATIONS = (1, 2, 4)
"""TCN's causal convolutions (kernel 2): each sees the last 2 outputs of the one below at this spacing."""
TCN_WINDOW = 1 + sum(TCN_DILATIONS)
"""Observations a TCN sees (its receptive field): the carry holds the last this many."""


class TCN(Policy):
    """TCN-16, the paper's future work (section 7: "it would be interesting to see if convolution could replace the
    RNN module"): RCN with its RNN replaced by a temporal-convolution module, outputs summed with the linear
    module's. Causal dilated 1-D convolutions (kernel 2, dilations `TCN_DILATIONS`, tanh, no padding) run over
    the last `TCN_WINDOW` observations, so the top layer's single output step is the features of the newest
    observation, computed from exactly the window.

    The carry is (window, features): the window of observations (oldest first), which is the TCN's whole memory,
    and the last features, kept only so that rhythm plots can show them (as an LSTM's h beside its c). An episode
    starts from an all-zero window, as a recurrent net starts from a zero state. Without biases, 16 channels give
    about RCN-32's parameter count (HalfCheetah-v4: 1766 against 1862).
    """

    def initial_carry(self, batch_shape=()):
        if self.observation_size is None:
            raise ValueError("arch tcn needs observation_size (make_policy(..., observation_size=N))")
        return (jnp.zeros((*batch_shape, TCN_WINDOW, self.observation_size)),
                jnp.zeros((*batch_shape, self.hidden_size)))

    @nn.compact
    def __call__(self, carry, obs):
        window = jnp.concatenate([carry[0][..., 1:, :], obs[..., None, :]], axis=-2)
        x = window
        for layer, dilation in enumerate(TCN_DILATIONS):
            conv = nn.Conv(self.hidden_size, (2,), kernel_dilation=(dilation,), padding="VALID",
                           use_bias=self.use_bias, name=f"conv{layer}")
            x = jnp.tanh(conv(x))
        features = x[..., -1, :]
        return (window, features), self.bound(self.output("linear")(obs) + self.output("readout")(features))


_ARCHS = {"mlp": MLP, "scn": SCN, "rnn": RNN, "rcn": RCN, "gru": GRU, "lstm": LSTM, "tcn": TCN}


def make_policy(
    arch: str,
    action_size: int,
    *,
    hidden_size: int | None = None,
    use_bias: bool = False,
    action_low: tuple[float, ...] | None = None,
    action_high: tuple[float, ...] | None = None,
    action_bound: str = "tanh",
    output_tanh: bool = False,
    gates: str = "standard",
    observation_size: int | None = None,
) -> Policy:
    """Builds a policy module.

    Args:
      arch: one of `ARCH_NAMES`.
      action_size: number of actions.
      hidden_size: hidden units; None takes the paper's size for the arch (`DEFAULT_HIDDEN_SIZE`).
      use_bias: add a bias to every affine map (the paper removes them; Figure 4 adds them back).
      action_low, action_high: per-action bounds; None means [-1, 1].
      action_bound: "tanh" squashes raw outputs into the bounds, "clip" clips them, "none" leaves them (a critic).
      output_tanh: tanh on the output layer of MLP and of SCN's nonlinear branch (the paper's original code).
      gates: GRU and LSTM gate forms, one of `GATES` ("original": the paper's code; see `GRU`, `LSTM`).
      observation_size: the observations' size; needed by tcn, whose carry is a window of observations.

    Returns:
      An unbound Flax module; `init(key, carry, obs)` makes its parameters.
    """
    if arch not in _ARCHS:
        raise ValueError(f"unknown arch {arch!r}; valid choices: {', '.join(ARCH_NAMES)}")
    if action_bound not in (*ACTION_BOUNDS, UNBOUNDED):
        raise ValueError(f"unknown action_bound {action_bound!r}; valid choices: {', '.join(ACTION_BOUNDS)}, "
                         f"{UNBOUNDED} (a value function)")
    if gates not in GATES:
        raise ValueError(f"unknown gates {gates!r}; valid choices: {', '.join(GATES)}")
    size = DEFAULT_HIDDEN_SIZE[arch] if hidden_size is None else hidden_size
    return _ARCHS[arch](
        observation_size=observation_size,
        action_size=action_size,
        hidden_size=size,
        use_bias=use_bias,
        action_low=None if action_low is None else tuple(action_low),
        action_high=None if action_high is None else tuple(action_high),
        action_bound=action_bound,
        output_tanh=output_tanh,
        gates=gates,
    )


def init_params(policy: Policy, key: jax.Array, observation_size: int):
    """The policy's parameters for one unbatched observation.

    Jitted: run op by op, Flax's initialisers took 35 s on CPU for RCN-32; compiled, under a second, with
    bit-identical values.
    """

    def init(key):
        return policy.init(key, policy.initial_carry(()), jnp.zeros((observation_size,)))["params"]

    return jax.jit(init)(key)


def param_count(params) -> int:
    """Number of scalars in a parameter tree."""
    return sum(x.size for x in jax.tree_util.tree_leaves(params))

"""The episode of a batch of policies, scanned in chunks, with the alive mask as part of the rollout."""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
from flax import struct

from rcnjax import normalize
from rcnjax.tasks.protocol import SKIP


@struct.dataclass
class RolloutResult:
    """What one batched episode returns; every field counts alive steps only."""

    returns: jax.Array  # (batch,) summed reward
    lengths: jax.Array  # (batch,) int32, steps taken while alive (the terminating step included)
    distances: jax.Array  # (batch,) forward distance: the root's x position (qpos[0]) at the end minus at the start
    moments: normalize.Moments  # observation sums over alive steps, about the stats' mean
    steps_run: jax.Array  # () int32, steps the batch was stepped for (a multiple of chunk_length, at most T)
    carry: object  # every member's policy carry after its last alive step


@struct.dataclass
class _Carry:
    env_state: object
    policy_carry: object
    alive: jax.Array  # (batch,) bool
    returns: jax.Array
    lengths: jax.Array
    x_start: jax.Array  # (batch,) qpos[0] at reset
    x_last: jax.Array  # (batch,) qpos[0] after the member's last alive step
    moments: normalize.Moments


def x_position(env_state) -> jax.Array:
    """The root's x position (qpos[0]), whose change over an episode is its forward distance."""
    return env_state.pipeline_state.q[..., 0]


def with_alive(env_state, alive):
    """The env state with its members' `info[SKIP]` set from `alive` (C physics does not step skipped members)."""
    return env_state.replace(info={**env_state.info, SKIP: ~alive})


def hold(alive: jax.Array, new, old):
    """`new` where `alive` (one flag per member on the leading axis of every leaf), `old` elsewhere."""
    return jax.tree_util.tree_map(lambda n, o: jnp.where(alive.reshape(alive.shape + (1,) * (n.ndim - 1)), n, o),
                                  new, old)


def make_step(env, policy, obs_clip: float | None, explore: bool = False, epsilon_decay: float = 0.0) -> Callable:
    """Builds `step(params, obs_stats, key, epsilon, env_state, policy_carry, alive, t)` for one member: the
    episode step that the rollout (vmapped) and the trace share.

    The policy acts on the normalised (and clipped) observation; with `explore`, the action is replaced by a
    uniformly random one with probability `epsilon` (minus `epsilon_decay` per step t, not below 0: the paper's
    code lowers epsilon before every env step), drawn from `key` and the time index `t` (so chunking or
    stopping early never changes the random numbers a step sees); a member that is not `alive` is marked for the
    physics to skip. Returns `(env_state, policy_carry, action, reward, ended)`: the reward is zero where the
    member was not alive or the reward is not finite, and `ended` is the task's `done` or a non-finite
    observation (as in Gym-v2's health checks).
    """
    low, high = policy.action_range()

    def step(params, obs_stats, key, epsilon, env_state, policy_carry, alive, t):
        policy_carry, action = policy.apply({"params": params}, policy_carry,
                                            normalize.normalize(obs_stats, env_state.obs, obs_clip))
        if explore:
            if epsilon_decay:
                epsilon = jnp.maximum(epsilon - epsilon_decay * t, 0.0)
            explore_key, action_key = jax.random.split(jax.random.fold_in(key, t))
            random_action = jax.random.uniform(action_key, action.shape, minval=low, maxval=high)
            action = jnp.where(jax.random.uniform(explore_key) < epsilon, random_action, action)
        env_state = env.step(with_alive(env_state, alive), action)
        reward = jnp.where(alive & jnp.isfinite(env_state.reward), env_state.reward, 0.0)
        ended = (env_state.done > 0) | ~jnp.all(jnp.isfinite(env_state.obs), axis=-1)
        return env_state, policy_carry, action, reward, ended

    return step


def _start(env, policy, keys: jax.Array, alive: jax.Array, policy_carry, bodies) -> tuple[jax.Array, _Carry]:
    """(every member's exploration key, the rollout's carry before its first step): each member's key split
    into its reset's and its exploration's, its env reset (with `bodies`, the scales of the bodies that vary, where
    given), its policy carry (None: the initial one)."""
    batch = alive.shape[0]
    reset_keys, explore_keys = jnp.moveaxis(jax.vmap(jax.random.split)(keys), 1, 0)
    reset = env.reset if bodies is None else (lambda key: env.reset(key, bodies))
    env_state = with_alive(jax.vmap(reset)(reset_keys), alive)
    return explore_keys, _Carry(
        env_state=env_state,
        policy_carry=policy.initial_carry((batch,)) if policy_carry is None else policy_carry,
        alive=alive,
        returns=jnp.zeros((batch,)),
        lengths=jnp.zeros((batch,), jnp.int32),
        x_start=x_position(env_state),
        x_last=x_position(env_state),
        moments=normalize.zero_moments(env.observation_size),
    )


def _chunked(body: Callable, carry: _Carry, chunk_length: int, episode_length: int) -> tuple[jax.Array, _Carry]:
    """(steps run, carry) of `body(carry, t)` scanned in chunks of `chunk_length` steps, a `lax.while_loop` over
    the chunks stopping once t reaches `episode_length` or no member is alive."""
    def chunk(loop):
        t0, carry = loop
        carry, _ = jax.lax.scan(lambda c, t: (body(c, t), None), carry, t0 + jnp.arange(chunk_length))
        return t0 + chunk_length, carry

    def running(loop):
        t0, carry = loop
        return (t0 < episode_length) & jnp.any(carry.alive)

    return jax.lax.while_loop(running, chunk, (jnp.zeros((), jnp.int32), carry))


def make_rollout(env, policy, episode_length: int, chunk_length: int, obs_clip: float | None,
                 explore: bool = False, epsilon_decay: float = 0.0) -> Callable:
    """Builds `rollout(params, obs_stats, keys, epsilon, alive, policy_carry=None) -> RolloutResult` for a batch of
    policies.

    Args:
      env: a brax-style env (`reset`, `step`, `observation_size`, `action_size`).
      policy: a module from `rcnjax.make_policy`.
      episode_length: the truncation horizon T.
      chunk_length: steps per `lax.scan` chunk; a `lax.while_loop` over chunks stops once every episode of the
        batch has ended, so short episodes cost less. T = chunk_length gives one plain scan.
      obs_clip: normalised observations are clipped to [-obs_clip, obs_clip]; None: not clipped.
      explore: build the paper's epsilon-random actions in (off, the step draws no random numbers at all).
      epsilon_decay: how much each member's epsilon falls per step of its episode (see `make_step`).

    The returned function takes `params` with a leading batch axis, the observation statistics used to
    normalise inputs (fixed during the episode), one PRNG key per member (its reset and its exploration draw from
    it alone, so a member's episode does not depend on the rest of the batch or on how the batch is split over
    devices), `epsilon` (batch,): the probability of replacing each member's action by a uniformly random one
    at each step (ignored unless `explore`), and `alive` (batch,): members that start dead accrue nothing.
    Each step marks members that are not alive in their env state's `info[SKIP]`: C physics does not step them,
    so dead members cost nothing there (MJX, vmapped, steps everyone). `policy_carry` is every member's policy
    carry at the start (None: the policy's initial carry); where it is given, a member's carry stops changing
    after its last alive step (without it nothing is held, so the program is the one of a rollout that returns
    no carry), and the result returns it. `bodies` ({quantity: scale}, scalars) sets the scales of the bodies
    that vary (`randomize.*`) as data, as a sweep over them gives them; None: the env's own.
    """
    chunk_length = min(chunk_length, episode_length)  # steps past the episode's end would be stepped for nothing
    member_step = jax.vmap(make_step(env, policy, obs_clip, explore, epsilon_decay),
                           in_axes=(0, None, 0, 0, 0, 0, 0, None))

    def step(params, obs_stats, keys, epsilon, carry: _Carry, t, held: bool):
        alive = carry.alive & (t < episode_length)
        moments = normalize.accumulate(carry.moments, carry.env_state.obs, alive, obs_stats.mean)
        env_state, policy_carry, _, reward, ended = member_step(params, obs_stats, keys, epsilon, carry.env_state,
                                                                carry.policy_carry, alive, t)
        return _Carry(
            env_state=env_state,
            policy_carry=hold(alive, policy_carry, carry.policy_carry) if held else policy_carry,
            alive=alive & ~ended,
            returns=carry.returns + reward,
            lengths=carry.lengths + alive.astype(jnp.int32),
            x_start=carry.x_start,
            x_last=jnp.where(alive, x_position(env_state), carry.x_last),
            moments=moments,
        )

    def rollout(params, obs_stats, keys, epsilon, alive, policy_carry=None, bodies=None) -> RolloutResult:
        explore_keys, carry = _start(env, policy, keys, alive, policy_carry, bodies)
        held = policy_carry is not None
        steps_run, carry = _chunked(lambda c, t: step(params, obs_stats, explore_keys, epsilon, c, t, held), carry,
                                    chunk_length, episode_length)
        return RolloutResult(carry.returns, carry.lengths, carry.x_last - carry.x_start, carry.moments,
                             jnp.minimum(steps_run, episode_length), carry.policy_carry)

    return rollout


def hidden_units(carry) -> jax.Array:
    """The hidden state a recurrent carry exposes (h of an LSTM); an empty vector for feed-forward policies."""
    if isinstance(carry, tuple):
        return carry[-1] if carry else jnp.zeros((0,))
    return carry


def make_trace(env, policy, episode_length: int, obs_clip: float | None) -> Callable:
    """Builds `trace(params, obs_stats, key) -> dict` recording one unbatched episode step by step; `key` is a
    member's key as the rollout takes it (its reset draws from it the same way), so the trace of the key of an
    evaluation episode is that episode.

    The returned arrays have a leading time axis of `episode_length`: `qpos` (the physics position before each
    step, for rendering), `action`, `hidden` (hidden units after the step, empty for feed-forward archs),
    `reward`, `alive` (whether the step belongs to the episode) and `x` (the root's x position after the step).
    Each step is the rollout's own (`make_step`), without exploration.
    """
    step = make_step(env, policy, obs_clip)

    def trace(params, obs_stats, key):
        reset_key, explore_key = jax.random.split(key)

        def body(carry, t):
            env_state, policy_carry, alive = carry
            new_state, policy_carry, action, reward, ended = step(params, obs_stats, explore_key, 0.0, env_state,
                                                                  policy_carry, alive, t)
            record = {"qpos": env_state.pipeline_state.q, "action": action, "hidden": hidden_units(policy_carry),
                      "reward": reward, "alive": alive, "x": x_position(new_state)}
            return (new_state, policy_carry, alive & ~ended), record

        alive = jnp.asarray(True)
        start = (with_alive(env.reset(reset_key), alive), policy.initial_carry(()), alive)
        _, records = jax.lax.scan(body, start, jnp.arange(episode_length))
        return records

    return trace


def evaluation_share(episodes: int, shares: int) -> int:
    """Evaluation episodes each of `shares` devices runs (all of them together at least `episodes`)."""
    return -(-episodes // shares)


def evaluation_mean(values: jax.Array, alive: jax.Array, episodes: int, comm) -> jax.Array:
    """The mean of a device's evaluation episodes' `values` where `alive` (its share of the `episodes`), summed
    over the devices (`comm`)."""
    return comm.sum(jnp.sum(jnp.where(alive, values, 0))) / episodes

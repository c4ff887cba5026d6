"""Proximal Policy Optimization (Schulman et al. 2017) as an algorithm of the training loop (`rcnjax.loop`), for
every architecture of the zoo: the paper's future work (sections 6 and 7: "GRUs and LSTMs may achieve higher
rewards with an optimization algorithm like PPO").

The actor is the config's policy, its bounded action the mean of a Gaussian with a state-independent log-std, so
the saved policy (its parameters and observation statistics) is evaluated, plotted and compared as ES's is. The
critic is a second network of the same architecture with one unbounded output. An iteration (the loop's
"generation") steps `ppo.num_envs` environments `ppo.num_steps` times from where the last one left them
(each env resets itself where an episode ends, its carries with it), computes GAE, and trains on the data for
`ppo.update_epochs` epochs of minibatches of whole windows: a recurrent net is replayed over each window of
`ppo.window` steps from the carry stored at the window's start, reset where an episode began inside it (truncated
backpropagation through time, as PureJaxRL's `ppo_rnn` does per rollout). The defaults are CleanRL's
(`ppo_continuous_action.py`): observation and reward normalisation, the clipped surrogate and value losses,
advantage normalisation, gradient clipping, a linearly annealed learning rate.

Timesteps are alive env steps, the evaluation episodes of the deterministic policy included, as ES counts them, so
a PPO timestep and an ES timestep are the same env step. An episode cut at `episode_length` is not a terminal
state: its last reward is bootstrapped with the critic's value of the observation it was cut at.
"""

from __future__ import annotations

import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct

from rcnjax import normalize
from rcnjax import mesh as mesh_lib
from rcnjax.algos import ppo_spec
from rcnjax.algos.ppo_spec import METRICS
from rcnjax.config import Config
from rcnjax.model import Model
from rcnjax.policies import UNBOUNDED, init_params, make_policy
from rcnjax.rollout import evaluation_mean, evaluation_share, hold, make_rollout, with_alive


def gae(rewards: jax.Array, values: jax.Array, dones: jax.Array, last_value: jax.Array, gamma, lam):
    """(advantages, returns) by generalised advantage estimation (Schulman et al. 2016, eq. 16), time on the
    leading axis.

    Args:
      rewards, values, dones: (T, ...) each step's reward, the critic's value of the state it was taken in, and
        whether it ended the episode (then nothing after it is bootstrapped).
      last_value: (...) the critic's value of the state after the last step.
      gamma, lam: the discount and GAE's lambda.
    """
    next_values = jnp.concatenate([values[1:], last_value[None]])
    live = 1.0 - dones.astype(values.dtype)

    def back(advantage, step):
        reward, value, next_value, alive = step
        delta = reward + gamma * next_value * alive - value
        advantage = delta + gamma * lam * alive * advantage
        return advantage, advantage

    _, advantages = jax.lax.scan(back, jnp.zeros_like(last_value), (rewards, values, next_values, live), reverse=True)
    return advantages, advantages + values


def clipped_surrogate(ratio: jax.Array, advantages: jax.Array, clip_coef) -> jax.Array:
    """PPO's clipped policy loss (Schulman et al. 2017, eq. 7, negated to be minimised), averaged."""
    return jnp.mean(jnp.maximum(-advantages * ratio, -advantages * jnp.clip(ratio, 1.0 - clip_coef, 1.0 + clip_coef)))


def value_loss(values: jax.Array, old_values: jax.Array, returns: jax.Array, clip_coef, clipped: bool) -> jax.Array:
    """Half the mean squared error of the values; with `clipped`, the larger of it and the error of the values
    clipped to within `clip_coef` of the rollout's (CleanRL's `clip_vloss`)."""
    error = jnp.square(values - returns)
    if clipped:
        within = old_values + jnp.clip(values - old_values, -clip_coef, clip_coef)
        error = jnp.maximum(error, jnp.square(within - returns))
    return 0.5 * jnp.mean(error)


def gaussian_log_prob(x: jax.Array, mean: jax.Array, log_std: jax.Array) -> jax.Array:
    """log N(x; mean, exp(log_std)^2), summed over the last axis (independent actions)."""
    return jnp.sum(-0.5 * jnp.square((x - mean) / jnp.exp(log_std)) - log_std - 0.5 * math.log(2 * math.pi), axis=-1)


def gaussian_entropy(log_std: jax.Array) -> jax.Array:
    """The entropy of the Gaussian head, summed over actions."""
    return jnp.sum(log_std + 0.5 * math.log(2 * math.pi * math.e))


def replay(module, params, carry, obs: jax.Array, starts: jax.Array) -> jax.Array:
    """The outputs of `module` over windows of steps (truncated BPTT): every window from its stored `carry`, the
    carry reset to the module's initial one before a step that starts an episode.

    Args:
      carry: the carries at the windows' starts, (M, ...).
      obs: (M, W, obs_size) the windows' observations; `starts`: (M, W) bool.

    Returns:
      (M, W, outputs).
    """
    initial = module.initial_carry((obs.shape[0],))
    if not jax.tree_util.tree_leaves(initial):  # feed-forward: every step at once
        return module.apply({"params": params}, (), obs)[1]

    def step(carry, inputs):
        obs, start = inputs
        carry, out = module.apply({"params": params}, hold(start, initial, carry), obs)
        return carry, out

    _, outs = jax.lax.scan(step, carry, (jnp.swapaxes(obs, 0, 1), jnp.swapaxes(starts, 0, 1)))
    return jnp.swapaxes(outs, 0, 1)


@struct.dataclass
class Envs:
    """The environments between iterations: each one's state, carries and counters of its current episode."""

    env_state: Any  # (num_envs, ...) the task's state
    actor_carry: Any
    critic_carry: Any
    step: jax.Array  # (num_envs,) int32, steps into the current episode
    episode_return: jax.Array  # (num_envs,) the current episode's return so far
    discounted: jax.Array  # (num_envs,) its discounted return so far (what reward normalisation scales by)
    last_return: jax.Array  # (num_envs,) the return of the env's last finished episode (nan before one)
    last_length: jax.Array  # (num_envs,) int32, its length (0 before one)


@struct.dataclass
class PPOState:
    """Everything a PPO run needs to continue; every field an array (a trial axis is added by `jax.vmap`)."""

    params: Any  # the actor: the policy's parameters (its action is the Gaussian's mean)
    critic: Any  # the value function's parameters
    log_std: jax.Array  # (action_size,) the Gaussian's log standard deviation
    opt_state: Any  # Adam's, over {"actor", "critic", "log_std"}
    obs_stats: normalize.RunningStats
    return_stats: normalize.RunningStats  # of the discounted returns, (1,)
    envs: Envs
    key: jax.Array  # iteration g draws from fold_in(key, g)
    generation: jax.Array  # () int32, iterations completed
    timesteps: jax.Array  # () int32, alive env steps so far (evaluation episodes included)
    hyper: Any = None  # the trial's scalar hyperparameters ({name: () float32})


HYPERPARAMETERS = tuple(key.removeprefix("ppo.") for key in ppo_spec.HYPERPARAMETERS)
"""PPO's scalar hyperparameters, data in each trial's state (`sweep.ppo.NAME=`)."""


def make_optimizer() -> optax.GradientTransformation:
    """Adam (eps 1e-5, as CleanRL) after clipping the global gradient norm, both values held in the state."""
    def rule(learning_rate, max_grad_norm):
        return optax.chain(optax.clip_by_global_norm(max_grad_norm), optax.adam(learning_rate, eps=1e-5))

    return optax.inject_hyperparams(rule, hyperparam_dtype=jnp.float32)(learning_rate=0.0, max_grad_norm=0.0)


class PPO:
    """PPO as an algorithm of `rcnjax.loop`. Each device steps its share of the environments; the iteration's
    data is gathered, so every device computes the same update (only trajectories cross devices)."""

    columns = METRICS

    def __init__(self, config: Config, model: Model, shares: int):
        self.config, self.model, self.shares = config, model, shares
        ppo, env, policy = config.ppo, model.env, model.policy
        self.critic = make_policy(config.arch, 1, hidden_size=config.hidden_size, use_bias=ppo.critic_bias,
                                  action_bound=UNBOUNDED, gates=config.gates, observation_size=env.observation_size)
        self.optimizer = make_optimizer()
        self.local_envs = ppo.num_envs // shares
        self.local_evals = evaluation_share(config.eval_episodes, shares)
        self.low, self.high = policy.action_range()
        self.evaluate = make_rollout(env, policy, config.episode_length, config.chunk_length, config.input_clip)

    def hyperparameters(self, config: Config) -> dict[str, np.ndarray]:
        """The scalar hyperparameters of `config` (one point of a sweep) as a trial's state holds them."""
        return {name: np.float32(getattr(config.ppo, name)) for name in HYPERPARAMETERS}

    def init(self, key: jax.Array, hyper: dict[str, jax.Array]) -> PPOState:
        """One trial's state before its first iteration: fresh networks and freshly reset environments."""
        actor_key, critic_key, env_key, run_key = jax.random.split(key, 4)
        config, env = self.config, self.model.env
        size = env.observation_size
        params, critic = init_params(self.model.policy, actor_key, size), init_params(self.critic, critic_key, size)
        log_std = jnp.full((env.action_size,), config.ppo.init_log_std, jnp.float32)
        num_envs = config.ppo.num_envs
        envs = Envs(
            env_state=self.reset(jax.random.split(env_key, num_envs)),
            actor_carry=self.model.policy.initial_carry((num_envs,)),
            critic_carry=self.critic.initial_carry((num_envs,)),
            step=jnp.zeros((num_envs,), jnp.int32),
            episode_return=jnp.zeros((num_envs,)),
            discounted=jnp.zeros((num_envs,)),
            last_return=jnp.full((num_envs,), jnp.nan, jnp.float32),
            last_length=jnp.zeros((num_envs,), jnp.int32),
        )
        return PPOState(params=params, critic=critic, log_std=log_std,
                        opt_state=self.optimizer.init({"actor": params, "critic": critic, "log_std": log_std}),
                        obs_stats=normalize.init_stats(size), return_stats=normalize.init_stats(1), envs=envs,
                        key=run_key, generation=jnp.zeros((), jnp.int32), timesteps=jnp.zeros((), jnp.int32),
                        hyper=hyper)

    def reset(self, keys: jax.Array):
        """Fresh episodes' states, one per key, every env marked alive."""
        return with_alive(jax.vmap(self.model.env.reset)(keys), jnp.ones((keys.shape[0],), bool))

    def collect(self, state: PPOState, envs: Envs, key: jax.Array, env_ids: jax.Array):
        """`ppo.num_steps` steps of this share's envs: (the envs after them, the steps' records (envs, T, ...), the
        critic's value after the last step, the observations' moments)."""
        config, policy, critic, env = self.config, self.model.policy, self.critic, self.model.env
        clip, hyper, count = config.input_clip, state.hyper, env_ids.shape[0]
        std = jnp.exp(state.log_std)
        act = lambda carry, obs: policy.apply({"params": state.params}, carry, obs)
        value = lambda carry, obs: critic.apply({"params": state.critic}, carry, obs)
        seen = lambda obs: normalize.normalize(state.obs_stats, obs, clip)

        def step(loop, t):
            envs, moments = loop
            moments = normalize.accumulate(moments, envs.env_state.obs, jnp.ones((count,), bool), state.obs_stats.mean)
            keys = jax.vmap(lambda i: jax.random.split(jax.random.fold_in(jax.random.fold_in(key, i), t)))(env_ids)
            obs = seen(envs.env_state.obs)
            actor_carry, mean = act(envs.actor_carry, obs)
            critic_carry, values = value(envs.critic_carry, obs)
            action = mean + std * jax.vmap(lambda k: jax.random.normal(k, mean.shape[1:]))(keys[:, 0])
            env_state = jax.vmap(env.step)(envs.env_state, jnp.clip(action, self.low, self.high))
            reward = jnp.where(jnp.isfinite(env_state.reward), env_state.reward, 0.0)
            ended = (env_state.done > 0) | ~jnp.all(jnp.isfinite(env_state.obs), axis=-1)
            length = envs.step + 1
            truncated = ~ended & (length >= config.episode_length)
            # A cut episode's last reward is bootstrapped with the value of where it was cut (the critic goes on).
            _, cut_values = value(critic_carry, seen(jnp.where(jnp.isfinite(env_state.obs), env_state.obs, 0.0)))
            finished = ended | truncated
            episode_return = envs.episode_return + reward
            discounted = envs.discounted * hyper["gamma"] + reward
            fresh = jax.lax.cond(jnp.any(finished), self.reset, lambda _: env_state, keys[:, 1])
            record = {"obs": obs, "start": envs.step == 0, "action": action,
                      "log_prob": gaussian_log_prob(action, mean, state.log_std), "value": values[:, 0],
                      "reward": reward, "done": finished, "bootstrap": jnp.where(truncated, cut_values[:, 0], 0.0),
                      "discounted": discounted, "actor_carry": envs.actor_carry, "critic_carry": envs.critic_carry}
            envs = Envs(
                env_state=hold(finished, fresh, env_state),
                actor_carry=hold(finished, policy.initial_carry((count,)), actor_carry),
                critic_carry=hold(finished, critic.initial_carry((count,)), critic_carry),
                step=jnp.where(finished, 0, length),
                episode_return=jnp.where(finished, 0.0, episode_return),
                discounted=jnp.where(finished, 0.0, discounted),
                last_return=jnp.where(finished, episode_return, envs.last_return),
                last_length=jnp.where(finished, length, envs.last_length),
            )
            return (envs, moments), record

        (envs, moments), records = jax.lax.scan(step, (envs, normalize.zero_moments(env.observation_size)),
                                                jnp.arange(config.ppo.num_steps))
        _, last_value = value(envs.critic_carry, seen(envs.env_state.obs))
        records = jax.tree_util.tree_map(lambda x: jnp.swapaxes(x, 0, 1), records)  # (envs, T, ...)
        return envs, records, last_value[:, 0], moments

    def advantages(self, state: PPOState, records: dict, last_value: jax.Array):
        """(advantages, returns, the return statistics after this iteration); advantages and returns (envs, T)."""
        ppo, hyper = self.config.ppo, state.hyper
        return_stats = state.return_stats
        rewards = records["reward"]
        if ppo.normalize_reward:  # CleanRL's NormalizeReward: the statistics include this iteration's returns
            discounted = records["discounted"].reshape(-1, 1)
            return_stats = normalize.update(
                return_stats, normalize.accumulate(normalize.zero_moments(1), discounted,
                                                   jnp.ones(discounted.shape[:1], bool), return_stats.mean),
                return_stats.mean)
            scale = jnp.sqrt(return_stats.variance + 1e-8)[0]  # CleanRL's: sqrt(var + 1e-8), no floor
            rewards = jnp.clip(rewards / scale, -ppo.reward_clip, ppo.reward_clip)
        rewards = rewards + hyper["gamma"] * records["bootstrap"]
        time_major = lambda x: jnp.swapaxes(x, 0, 1)
        advantages, returns = gae(time_major(rewards), time_major(records["value"]), time_major(records["done"]),
                                  last_value, hyper["gamma"], hyper["gae_lambda"])
        return time_major(advantages), time_major(returns), return_stats

    def loss(self, trainable: dict, batch: dict, hyper: dict):
        """(the loss, its parts) on a minibatch of windows (M, W, ...)."""
        mean = replay(self.model.policy, trainable["actor"], batch["actor_carry"], batch["obs"], batch["start"])
        values = replay(self.critic, trainable["critic"], batch["critic_carry"], batch["obs"], batch["start"])[..., 0]
        log_prob = gaussian_log_prob(batch["action"], mean, trainable["log_std"])
        log_ratio = log_prob - batch["log_prob"]
        ratio = jnp.exp(log_ratio)
        advantages = batch["advantages"]
        if self.config.ppo.norm_adv:
            advantages = (advantages - jnp.mean(advantages)) / (jnp.std(advantages) + 1e-8)
        policy_loss = clipped_surrogate(ratio, advantages, hyper["clip_coef"])
        v_loss = value_loss(values, batch["value"], batch["returns"], hyper["clip_coef"], self.config.ppo.clip_vloss)
        entropy = gaussian_entropy(trainable["log_std"])
        total = policy_loss - hyper["ent_coef"] * entropy + hyper["vf_coef"] * v_loss
        return total, {"policy_loss": policy_loss, "value_loss": v_loss, "entropy": entropy,
                       "approx_kl": jnp.mean(ratio - 1.0 - log_ratio),
                       "clip_fraction": jnp.mean((jnp.abs(ratio - 1.0) > hyper["clip_coef"]).astype(jnp.float32))}

    def windows(self, records: dict, advantages: jax.Array, returns: jax.Array) -> dict:
        """The iteration's data as windows (envs x num_steps / window, window, ...), carries at their starts."""
        window = self.config.ppo.window
        steps = {k: records[k] for k in ("obs", "start", "action", "log_prob", "value")}
        steps.update(advantages=advantages, returns=returns)
        cut = lambda x: x.reshape(x.shape[0] * (x.shape[1] // window), window, *x.shape[2:])
        data = jax.tree_util.tree_map(cut, steps)
        first = lambda x: x[:, ::window].reshape(-1, *x.shape[2:])
        data.update(actor_carry=jax.tree_util.tree_map(first, records["actor_carry"]),
                    critic_carry=jax.tree_util.tree_map(first, records["critic_carry"]))
        return data

    def update(self, state: PPOState, data: dict, key: jax.Array):
        """(trainable, opt_state, the mean of each loss part) after the epochs of minibatches."""
        ppo, hyper = self.config.ppo, state.hyper
        fraction = jnp.clip(1.0 - state.timesteps / self.config.timesteps, 0.0, 1.0) if ppo.anneal_lr else 1.0
        opt_state = state.opt_state._replace(hyperparams={
            "learning_rate": jnp.asarray(hyper["learning_rate"] * fraction, jnp.float32),
            "max_grad_norm": jnp.asarray(hyper["max_grad_norm"], jnp.float32)})
        trainable = {"actor": state.params, "critic": state.critic, "log_std": state.log_std}
        count = jax.tree_util.tree_leaves(data)[0].shape[0]
        grad = jax.grad(self.loss, has_aux=True)

        def epoch(carry, key):
            order = jax.random.permutation(key, count)
            batches = jax.tree_util.tree_map(
                lambda x: x[order].reshape(ppo.num_minibatches, count // ppo.num_minibatches, *x.shape[1:]), data)

            def minibatch(carry, batch):
                trainable, opt_state = carry
                grads, parts = grad(trainable, batch, hyper)
                updates, opt_state = self.optimizer.update(grads, opt_state, trainable)
                return (optax.apply_updates(trainable, updates), opt_state), parts

            return jax.lax.scan(minibatch, carry, batches)

        (trainable, opt_state), parts = jax.lax.scan(epoch, (trainable, opt_state),
                                                     jax.random.split(key, ppo.update_epochs))
        parts = jax.tree_util.tree_map(jnp.mean, parts)
        parts["learning_rate"] = opt_state.hyperparams["learning_rate"]
        return trainable, opt_state, parts

    def evaluation(self, state: PPOState, key: jax.Array, active, comm: mesh_lib.Collectives):
        """(whether this iteration evaluates, the deterministic policy's episodes on this share): every
        `eval_every` iterations, and at the last one, so that a run ends with its final policy evaluated."""
        config, ppo = self.config, self.config.ppo
        last = state.timesteps + ppo.num_envs * ppo.num_steps >= config.timesteps
        evaluate = ((state.generation + 1) % config.eval_every == 0) | last
        eval_ids = comm.index() * self.local_evals + jnp.arange(self.local_evals)
        alive = active & evaluate & (eval_ids < config.eval_episodes)
        batch = lambda x: jnp.broadcast_to(x, (self.local_evals, *x.shape))
        result = self.evaluate(jax.tree_util.tree_map(batch, state.params), state.obs_stats,
                               jax.vmap(jax.random.fold_in, (None, 0))(key, eval_ids), jnp.zeros((self.local_evals,)),
                               alive)
        return evaluate, alive, result

    def generation(self, state: PPOState, comm: mesh_lib.Collectives = mesh_lib.OVER_MESH):
        """One iteration of one trial on this device's share of the envs: (the trial's new state, its metrics)."""
        config, ppo = self.config, self.config.ppo
        active = state.timesteps < config.timesteps
        rollout_key, update_key, eval_key = jax.random.split(jax.random.fold_in(state.key, state.generation), 3)
        start = comm.index() * self.local_envs
        mine = jax.tree_util.tree_map(lambda x: jax.lax.dynamic_slice_in_dim(x, start, self.local_envs), state.envs)
        envs, records, last_value, moments = self.collect(state, mine, rollout_key, start + jnp.arange(self.local_envs))
        envs, records, last_value = jax.tree_util.tree_map(comm.gather, (envs, records, last_value))
        advantages, returns, return_stats = self.advantages(state, records, last_value)
        trainable, opt_state, parts = self.update(state, self.windows(records, advantages, returns), update_key)
        obs_stats = state.obs_stats
        if ppo.normalize_obs:
            obs_stats = normalize.update(obs_stats, comm.sum(moments), state.obs_stats.mean)
        evaluate, eval_alive, result = self.evaluation(state, eval_key, active, comm)
        trained = ppo.num_envs * ppo.num_steps
        new_state = state.replace(params=trainable["actor"], critic=trainable["critic"], log_std=trainable["log_std"],
                                  opt_state=opt_state, obs_stats=obs_stats, return_stats=return_stats, envs=envs,
                                  generation=state.generation + 1,
                                  timesteps=state.timesteps + trained + comm.sum(jnp.sum(result.lengths)))
        # A trial that has used its budget stands still while the others finish.
        new_state = jax.tree_util.tree_map(lambda new, old: jnp.where(active, new, old), new_state, state)
        evaluated_mean = lambda x: evaluation_mean(x, eval_alive, config.eval_episodes, comm)
        finished = envs.last_length > 0
        some = jnp.maximum(jnp.sum(finished), 1)
        return new_state, {
            "generation": new_state.generation, "timesteps": new_state.timesteps, "active": active,
            "evaluated": evaluate,
            "train_return": jnp.where(jnp.any(finished), jnp.sum(jnp.where(finished, envs.last_return, 0.0)) / some,
                                      jnp.nan),
            "train_length": jnp.where(jnp.any(finished), jnp.sum(envs.last_length) / some, jnp.nan),
            "eval_return": evaluated_mean(result.returns), "eval_length": evaluated_mean(result.lengths),
            "eval_distance": evaluated_mean(result.distances),
            "generation_timesteps": new_state.timesteps - state.timesteps, **parts,
        }

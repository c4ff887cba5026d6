"""PPO's declaration (`algo=ppo`): its settings (`ppo.*`), run defaults, checks, sweepable keys, metrics columns
and progress words. The algorithm itself is `rcnjax.algos.ppo.PPO`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from rcnjax.algos.spec import AlgorithmSpec, Parallel, fail, median
from rcnjax.columns import EVAL_DISTANCE, EVAL_LENGTH, GENERATION_TIMESTEPS, Column, schema
from rcnjax.options import checked


@dataclass(frozen=True)
class PPOConfig:
    """Proximal Policy Optimization (algo=ppo) hyperparameters: CleanRL's `ppo_continuous_action` MuJoCo defaults,
    with its one env of 2048 steps per iteration as 64 envs of 32 (the same batch, in 4x fewer steps of the
    program: on HalfCheetah-v4 a rollout of 16 x 128 took 0.84 s and one of 64 x 32 0.31 s, of which MuJoCo's
    stepping 0.32 s and 0.27 s)."""

    num_envs: int = checked(64, "positive", shape=True)
    """Environments stepped side by side, each continuing its episodes across iterations."""
    num_steps: int = checked(32, "positive", shape=True)
    """Steps of every env per iteration: an iteration trains on num_envs x num_steps of them."""
    window: int = checked(16, "positive", shape=True)
    """Truncated BPTT: the rollout is cut into windows of this many steps, each replayed from its stored carry."""
    num_minibatches: int = checked(32, "positive", shape=True)
    """Minibatches per epoch, each a set of whole windows."""
    update_epochs: int = checked(10, "positive", shape=True)
    """Passes over an iteration's data."""
    learning_rate: float = checked(3e-4, "positive")
    """Adam's step size (eps 1e-5), at the start when annealed."""
    anneal_lr: bool = True
    """Lower the learning rate linearly to 0 over the run's iterations."""
    gamma: float = checked(0.99, "positive")
    """Discount factor."""
    gae_lambda: float = checked(0.95, "non_negative")
    """GAE's lambda (Schulman et al. 2016)."""
    clip_coef: float = checked(0.2, "positive")
    """The surrogate's ratio clip, and the value clip when clip_vloss."""
    clip_vloss: bool = True
    """Clip the value loss around the rollout's values, as CleanRL does."""
    ent_coef: float = checked(0.0, "non_negative")
    """Entropy bonus coefficient."""
    vf_coef: float = checked(0.5, "non_negative")
    """Value loss coefficient."""
    max_grad_norm: float = checked(0.5, "positive")
    """Gradients are clipped to this global norm."""
    norm_adv: bool = True
    """Normalise advantages within each minibatch."""
    normalize_obs: bool = True
    """Normalise observations by running mean and std (updated after each iteration's rollout)."""
    obs_clip: float = checked(10.0, "positive")
    """Normalised observations are clipped to [-obs_clip, obs_clip]."""
    normalize_reward: bool = True
    """Scale rewards by the running std of the discounted return (CleanRL's NormalizeReward)."""
    reward_clip: float = checked(10.0, "positive")
    """Scaled rewards are clipped to [-reward_clip, reward_clip]."""
    init_log_std: float = 0.0
    """The Gaussian head's state-independent log standard deviation at the start."""
    critic_bias: bool = field(default=True, metadata={"shape": True})
    """The critic's layers have biases (whatever use_bias gives the actor): a value function needs its constant,
    which a bias-free network of normalised observations barely reaches (Hopper-v4's alive bonus)."""

    @property
    def input_clip(self) -> Optional[float]:
        """The clip on policy inputs: obs_clip on normalised observations, none on raw ones."""
        return self.obs_clip if self.normalize_obs else None


HYPERPARAMETERS = ("ppo.learning_rate", "ppo.gamma", "ppo.gae_lambda", "ppo.clip_coef", "ppo.ent_coef",
                   "ppo.vf_coef", "ppo.max_grad_norm")
"""The keys of PPO that are data in its training state (`sweep.KEY=`)."""

METRICS = schema((
    Column("train_return", float, "generation"),  # mean over the envs of their last finished episode's return
), (
    Column("train_length", float, "generation"),
    EVAL_LENGTH,
    EVAL_DISTANCE,
    GENERATION_TIMESTEPS,
    Column("policy_loss", float, "generation"),
    Column("value_loss", float, "generation"),
    Column("entropy", float, "generation"),
    Column("approx_kl", float, "generation"),
    Column("clip_fraction", float, "generation"),
    Column("learning_rate", float, "generation"),
))
"""The schema of a PPO run's metrics.csv, in column order (losses: means over the iteration's minibatches; its
`generation` column counts iterations)."""


class PPOSpec(AlgorithmSpec):
    name = "ppo"
    settings = PPOConfig
    doc = "PPO (ppo.* settings)"
    implementation = "rcnjax.algos.ppo:PPO"
    columns = METRICS
    unit = "iter"
    units = "iterations"
    # PPO evaluates its deterministic policy less often: an iteration is 2048 steps, and evaluation episodes count
    # in timesteps as ES's do (at most 4000 steps per 20 iterations, 9%).
    run_defaults = {"eval_every": 20}
    usage = (("algo=ppo", "train by PPO instead of ES (its settings: ppo.KEY=VALUE)"),)

    def check(self, config) -> None:
        ppo = config.ppo
        for key in ("gamma", "gae_lambda"):
            if getattr(ppo, key) > 1:
                fail(f"ppo.{key}={getattr(ppo, key)} is not valid: it must be at most 1")
        if ppo.num_steps % ppo.window:
            divisors = [str(w) for w in range(1, min(ppo.num_steps, 64) + 1) if not ppo.num_steps % w]
            fail(f"ppo.window={ppo.window} is not valid: it must divide ppo.num_steps={ppo.num_steps} (for example "
                  f"{', '.join(divisors)})")
        windows = ppo.num_envs * ppo.num_steps // ppo.window
        if windows % ppo.num_minibatches:
            fail(f"ppo.num_minibatches={ppo.num_minibatches} is not valid: the {windows} windows of an iteration "
                  f"(ppo.num_envs x ppo.num_steps / ppo.window) must split into equal minibatches")
        if config.carry == "persist":
            fail("carry=persist is ES's (each perturbed member keeps its carry); PPO resets the carry where an "
                  "episode ends: drop carry= with algo=ppo")
        if config.es.strategy:
            fail(f"es.name={config.es.name} is an ES strategy; algo=ppo trains by gradient: drop es.name=")

    def hyperparameters(self, config) -> tuple[str, ...]:
        return HYPERPARAMETERS

    def parallel(self, config) -> Parallel:
        return Parallel(config.ppo.num_envs, 1, "ppo.num_envs")

    def input_clip(self, config) -> float | None:
        return config.ppo.input_clip

    def describe(self, config) -> str:
        return f"ppo, {config.ppo.num_envs} envs x {config.ppo.num_steps} steps per iteration"

    def progress(self, row: dict) -> str:  # the envs' last finished episodes
        return "train return " + (" " * 9 if row["train_return"] is None else f"{row['train_return']:9.1f}")

    def overview(self, rows: list[dict]) -> dict:
        return {"train_return": median(rows, "train_return")}

    def help_lines(self) -> list[str]:
        return [f"sweep.KEY= keys under algo=ppo: {', '.join(HYPERPARAMETERS)}"]


PPO_SPEC = PPOSpec()

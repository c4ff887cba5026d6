"""A config's env and policy: what training, loading and evaluating a policy share (no devices, no algorithm)."""

from __future__ import annotations

from typing import Any, NamedTuple

import jax

from rcnjax.config import Config
from rcnjax.policies import init_params, make_policy, param_count
from rcnjax.tasks.protocol import Task
from rcnjax.tasks.registry import action_bounds, make_env


class Model(NamedTuple):
    """A config's task and policy."""

    config: Config
    env: Task
    policy: Any  # a Flax module with the carry interface (`rcnjax.policies`)

    @property
    def param_count(self) -> int:
        shapes = jax.eval_shape(lambda: init_params(self.policy, jax.random.PRNGKey(0), self.env.observation_size))
        return param_count(shapes)


def policy_arguments(config: Config, env: Task) -> dict[str, Any]:
    """The arguments of `rcnjax.make_policy` that build a config's policy for its task: plain values (a run folder
    keeps them in policy.json, so that its policy loads without the task)."""
    low, high = action_bounds(env)
    return {"arch": config.arch, "action_size": env.action_size, "hidden_size": config.resolved_hidden_size,
            "use_bias": config.use_bias, "action_low": low, "action_high": high, "action_bound": config.action_bound,
            "output_tanh": config.output_tanh, "gates": config.gates, "observation_size": env.observation_size}


def make_model(config: Config) -> Model:
    """The env and policy of a config."""
    env = make_env(config.env, iterations=config.solver.iterations, ls_iterations=config.solver.ls_iterations,
                   physics=config.physics, terminate=config.terminate,
                   **({"randomize": varied} if (varied := config.randomize.varied(config.sweep)) else {}))
    return Model(config, env, make_policy(**policy_arguments(config, env)))

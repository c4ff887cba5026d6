"""A saved run's policies on bodies other than the one they trained on: `python -m rcnjax.eval run=RUN
robustness=QUANTITY:V1,V2,...` (QUANTITY one of `rcnjax.tasks.randomize.QUANTITIES`: every body's, geom's, actuator's
or dof's value times V; or `push`: the torso pushed along x with V newtons, negative backwards, for `push_steps`
control steps from step `push_step` of each episode).

Every trial's deterministic policy runs the same episodes (the plain evaluation's resets: `seed`, `episodes`) at
every value, in one compiled program on physics=c (each simulation its own model; the factor is its argument, so
the program is the plain evaluation's but for the engine's model values): at a value of 1 it is the plain
evaluation exactly, as is a push of 0. The JSON holds each trial's mean return and distance at each value, and the
return it retains: its mean return at the value over its mean return on the trained body (1; no push).
"""

from __future__ import annotations

import copy
import functools
import pathlib

from rcnjax.names import GYM_NAMES, RANDOMIZE_QUANTITIES
from rcnjax.options import OptionError
from rcnjax.run_folder import RunFolder

QUANTITIES = (*RANDOMIZE_QUANTITIES, "push")
"""What `robustness=` varies: a body's quantity (a factor), or a push of the torso (a force)."""


def parse(text: str, key: str = "robustness") -> tuple[str, tuple[float, ...]]:
    """(quantity, values) of `robustness=QUANTITY:V1,V2,...` (or another `key=`); OptionError (one line) where it
    is not that."""
    quantity, _, values = text.partition(":")
    if quantity not in QUANTITIES:
        raise OptionError(f"{key}={text!r}: {quantity!r} is not a quantity; choose one of "
                          f"{', '.join(QUANTITIES)} ({key}=body_mass:0.5,1,1.5)")
    try:
        numbers = tuple(float(v) for v in values.split(","))
    except ValueError:
        raise OptionError(f"{key}={text!r}: give the factors as numbers, {quantity}:0.5,1,1.5") from None
    if quantity != "push" and any(v <= 0 for v in numbers):
        raise OptionError(f"{key}={text!r}: every factor must be positive (1 is the trained body)")
    return quantity, numbers


def evaluate_robustness(run_dir: str | pathlib.Path, quantity: str, values: tuple[float, ...], episodes: int = 10,
                        checkpoint: str = "best", seed: int = 0, push_step: int = 100, push_steps: int = 10) -> dict:
    """Every trial's policy at every value of `quantity` (see the module's doc); the JSON's dict."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from rcnjax.eval import deterministic_episodes
    from rcnjax.rollout import make_rollout

    folder = RunFolder(run_dir)
    config = folder.config()
    pushing = quantity == "push"
    env = varying_env(config, quantity, push_step, push_steps)
    factors = (*values, 0.0 if pushing else 1.0)  # the trained body last: what each value's return is retained from

    def at(params, obs_stats, factor, policy):
        varied = at_value(env, quantity, factor, push_step, push_steps)
        rollout = make_rollout(varied, policy, config.episode_length, config.chunk_length, config.input_clip)
        result = deterministic_episodes(rollout, params, obs_stats, episodes, seed)
        return result.returns, result.distances

    trials, run = [], None
    for trial in range(config.trial_count):
        policy, params, obs_stats, meta = folder.policy(checkpoint, trial)
        run = run or jax.jit(functools.partial(at, policy=policy))  # one program for every factor and trial
        returns, distances = (np.array(x) for x in zip(*(jax.device_get(run(params, obs_stats, jnp.float32(f)))
                                                         for f in factors)))
        means = returns.mean(axis=1)
        trials.append({"trial": trial, "generation": meta.get("generation"),
                       "return_mean": means[:-1].tolist(), "distance_mean": distances.mean(axis=1)[:-1].tolist(),
                       "returns": returns[:-1].tolist(), "nominal_return": float(means[-1]),
                       "retained": (means[:-1] / means[-1]).tolist() if means[-1] else None})
    retained = np.array([t["retained"] for t in trials if t["retained"] is not None])
    return {"run": str(run_dir), "env": config.env, "arch": config.arch, "quantity": quantity,
            "values": list(values), "episodes": episodes, "seed": seed, "checkpoint": checkpoint,
            **({"push_step": push_step, "push_steps": push_steps} if pushing else {}),
            "physics": "c", "trials": trials,
            "return_mean": np.mean([t["return_mean"] for t in trials], axis=0).tolist(),
            "retained_mean": retained.mean(axis=0).tolist() if len(retained) else None}


def varying_env(config, quantity: str, push_step: int = 100, push_steps: int = 10, key: str = "robustness"):
    """The run's task on physics=c built to take `quantity`'s value as data (`at_value`): a body's factor, or a push.
    OptionError (one line, naming option `key`) where the run's task is not Gymnasium's."""
    from rcnjax.options import OptionError
    from rcnjax.tasks.registry import make_env

    if config.env not in GYM_NAMES:
        raise OptionError(f"{key}=: bodies are varied on Gymnasium's tasks (physics=c); this run trained on "
                          f"env={config.env} (brax's)")

    pushing = quantity == "push"
    return make_env(config.env, physics="c", terminate=config.terminate,
                    **({"push": (0.0, push_step, push_steps)} if pushing else {"scale": {quantity: 1.0}}))


def at_value(env, quantity: str, value, push_step: int = 100, push_steps: int = 10):
    """A copy of `varying_env`'s task at `value` (a factor of the body's quantity, or a push's force; a traced
    value inside jit, so one program serves every value)."""
    varied = copy.copy(env)
    if quantity == "push":
        varied.push = (value, push_step, push_steps)
    else:
        varied.scale = {quantity: value}
    return varied

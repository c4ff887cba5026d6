"""Rhythm of a recorded episode: the dominant period of each signal, estimated from its spectrum (`dominant_period`),
and one deterministic episode of a saved policy recorded step by step (`record`), on its trained body or on one with
a quantity scaled."""

from __future__ import annotations

import dataclasses
import pathlib
from typing import Any

import numpy as np


def dominant_period(signal: np.ndarray, dt: float) -> dict[str, float | None]:
    """The strongest non-constant component of a 1-D signal sampled every `dt` seconds.

    Returns:
      `period_seconds` and `period_steps` of the highest peak of the power spectrum (DC removed, Hann window),
      `frequency_hz`, and `power_fraction`: that peak's share of the total power (near 1 for a clean rhythm,
      small for noise). All None for a constant signal or one shorter than 4 samples.
    """
    signal = np.asarray(signal, dtype=np.float64)
    if signal.size < 4 or np.allclose(signal, signal.mean()):
        return {"period_seconds": None, "period_steps": None, "frequency_hz": None, "power_fraction": None}
    centered = (signal - signal.mean()) * np.hanning(signal.size)
    power = np.abs(np.fft.rfft(centered)) ** 2
    frequencies = np.fft.rfftfreq(signal.size, dt)
    peak = 1 + int(np.argmax(power[1:]))
    # Refine the peak between bins with a parabola through its neighbours (log power).
    offset = 0.0
    if 1 < peak < power.size - 1:
        a, b, c = np.log(power[peak - 1 : peak + 2] + 1e-300)
        denominator = a - 2 * b + c
        offset = 0.5 * (a - c) / denominator if denominator != 0 else 0.0
    frequency = (peak + offset) * frequencies[1]
    return {
        "period_seconds": float(1.0 / frequency),
        "period_steps": float(1.0 / (frequency * dt)),
        "frequency_hz": float(frequency),
        "power_fraction": float(power[peak] / power[1:].sum()),
    }


@dataclasses.dataclass(frozen=True)
class Episode:
    """One recorded episode's steps (those of the episode: `alive`) and their dominant periods."""

    run: str
    config: Any  # the run's Config
    meta: dict  # the policy's checkpoint, trial, generation
    seed: int
    body: str  # QUANTITY:FACTOR, or empty for the trained body
    dt: float
    actions: np.ndarray  # (steps, action_size)
    hidden: np.ndarray  # (steps, hidden units); no columns for feed-forward archs
    total_return: float
    distance: float  # the root's forward distance over the episode
    periods: list[dict]  # dominant_period of each action
    hidden_periods: list[dict]

    def numbers(self) -> dict:
        """What `rcnjax.plot rhythm` writes beside its PNG."""
        return {"run": self.run, **self.meta, "seed": self.seed, **({"body": self.body} if self.body else {}),
                "dt": self.dt, "steps": int(len(self.actions)), "return": self.total_return,
                "distance": self.distance, "actions": self.periods, "hidden": self.hidden_periods}


def record(run_dir: str | pathlib.Path, checkpoint: str = "best", seed: int = 0, trial: int = 0,
           body: str = "") -> Episode:
    """One deterministic episode of a trial's saved policy (the reset of `seed`), on a body with `body`'s quantity
    scaled (`QUANTITY:FACTOR`, physics=c on Gymnasium's tasks, as `rcnjax.eval robustness=`) where given."""
    if not body:
        return record_all(run_dir, checkpoint, seed, (trial,))[0][0]
    quantity, factor = parse_body(body)
    return record_all(run_dir, checkpoint, seed, (trial,), quantity, (factor,))[0][0]


def record_all(run_dir: str | pathlib.Path, checkpoint: str, seed: int, trials: tuple[int, ...],
               quantity: str | None = None, factors: tuple[float, ...] = (1.0,)) -> list[list[Episode]]:
    """`record` of each trial at each factor of `quantity` (None: the trained body), in one compiled program: the
    factor is an argument, as in `rcnjax.robustness`."""
    import jax
    import jax.numpy as jnp

    from rcnjax.model import make_model
    from rcnjax.robustness import at_value, varying_env
    from rcnjax.rollout import make_trace
    from rcnjax.run_folder import RunFolder

    folder = RunFolder(run_dir)
    config = folder.config()
    body_env = None if quantity is None else varying_env(config, quantity, key="body")  # refuses before building
    model = make_model(config)
    env = model.env if body_env is None else body_env

    def trace(params, obs_stats, factor):
        varied = env if quantity is None else at_value(env, quantity, factor)
        return make_trace(varied, model.policy, config.episode_length, config.input_clip)(
            params, obs_stats, jax.random.PRNGKey(seed))

    traced = jax.jit(trace)
    episodes = []
    for trial in trials:
        _, params, obs_stats, meta = folder.policy(checkpoint, trial)
        row = []
        for factor in factors:
            records = jax.device_get(traced(params, obs_stats, jnp.float32(factor)))
            body = "" if quantity is None else f"{quantity}:{factor:g}"
            row.append(_episode(run_dir, config, meta, seed, body, float(env.dt), records))
        episodes.append(row)
    return episodes


def _episode(run_dir, config, meta: dict, seed: int, body: str, dt: float, records: dict) -> Episode:
    alive = np.asarray(records["alive"])
    actions, hidden = np.asarray(records["action"])[alive], np.asarray(records["hidden"])[alive]
    x = np.asarray(records["x"])[alive]
    return Episode(
        run=str(run_dir), config=config, meta=meta, seed=seed, body=body, dt=dt, actions=actions, hidden=hidden,
        total_return=float(records["reward"].sum()),
        distance=float(x[-1] - np.asarray(records["qpos"])[0, 0]) if len(x) else 0.0,
        periods=[dominant_period(actions[:, i], dt) for i in range(actions.shape[1])],
        hidden_periods=[dominant_period(hidden[:, i], dt) for i in range(hidden.shape[1])])


def parse_body(body: str) -> tuple[str, float]:
    """(quantity, factor) of `body=QUANTITY:FACTOR`; OptionError (one line) where it is not one quantity of a body
    and one positive factor."""
    from rcnjax.options import OptionError
    from rcnjax.robustness import parse

    quantity, values = parse(body, "body")
    if quantity == "push" or len(values) != 1:
        raise OptionError(f"body={body!r}: give one quantity of a body and one factor, for example body=body_mass:1.5")
    return quantity, values[0]

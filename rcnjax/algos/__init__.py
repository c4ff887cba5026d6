"""The algorithms the training loop (`rcnjax.loop`) runs, chosen by the config."""

from __future__ import annotations

from rcnjax.algos.es import ES
from rcnjax.algos.evosax_es import EvosaxES
from rcnjax.algos.ppo import PPO


def make_algorithm(config, model, shares: int):
    """The algorithm of `config` for `model`, its population (PPO: its envs) split into `shares`: rcnjax's ES, ES
    with an evosax strategy (`es.name=evosax:<Strategy>`), or PPO (`algo=ppo`)."""
    if config.algo == "ppo":
        return PPO(config, model, shares)
    return (EvosaxES if config.es.strategy else ES)(config, model, shares)

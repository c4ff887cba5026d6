"""The algorithms the training loop (`rcnjax.loop`) runs, chosen by the config."""

from __future__ import annotations

from rcnjax.algos.es import ES
from rcnjax.algos.evosax_es import EvosaxES


def make_algorithm(config, model, shares: int):
    """The algorithm of `config` for `model`, its population split into `shares`: rcnjax's ES, or ES with an
    evosax strategy (`es.name=evosax:<Strategy>`)."""
    return (EvosaxES if config.es.strategy else ES)(config, model, shares)

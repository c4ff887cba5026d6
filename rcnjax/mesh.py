"""The device mesh a population is sharded over, multi-process start-up, and reading replicated results."""

from __future__ import annotations

import os
from typing import Callable, NamedTuple

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from rcnjax.procs import cores

AXIS = "population"
"""Name of the mesh axis the population is split along."""


def cpu_count() -> int:
    """Cores this process may run on."""
    return len(cores())


def expose_cpu_cores() -> None:
    """Makes XLA's CPU platform expose one device per core (XLA runs one program on about one core), unless the
    user has set XLA_FLAGS. Call before JAX first touches a backend; entry points do, the library never does."""
    if "XLA_FLAGS" not in os.environ:
        os.environ["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={cpu_count()}"


def initialize_distributed(dist) -> None:
    """Joins a multi-process run (a `DistConfig`); CPU collectives go over gloo. A no-op for one process, or
    when this process has joined already."""
    if not dist.enabled or jax.distributed.is_initialized():
        return
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    if dist.auto and dist.coordinator is None:
        jax.distributed.initialize()
    else:
        jax.distributed.initialize(coordinator_address=dist.coordinator, num_processes=dist.num_processes,
                                   process_id=dist.process_id)


class MeshError(ValueError):
    """The population cannot be split over the devices asked for; the message says what would work."""


def population_mesh(population: int, unit: int = 1, physics: str = "mjx", devices: int | None = None,
                    name: str = "population") -> Mesh:
    """A one-axis mesh over the devices of every process that the population (ES's members, PPO's envs) is split
    over evenly.

    Each device holds whole units of `unit` members (2: ES's antithetic pairs). With `devices` None: every device
    of every process for MJX, one per process for the C backend (MuJoCo's own threads use the cores); within one
    process, fewer devices are taken when the population does not divide evenly over all of them. `name` is the
    config key the errors name (ppo.num_envs for PPO).
    """
    pool = jax.devices()
    processes = sorted({d.process_index for d in pool})
    if physics == "c":
        pool = [next(d for d in pool if d.process_index == p) for p in processes]
    per_process = {p: [d for d in pool if d.process_index == p] for p in processes}
    fits = lambda n: population % (n * unit) == 0
    if devices is not None:
        if devices % len(processes) or devices // len(processes) > min(len(v) for v in per_process.values()):
            raise MeshError(f"devices={devices} is not valid: {len(processes)} process(es) with "
                            f"{min(len(v) for v in per_process.values())} device(s) each can give a multiple of "
                            f"{len(processes)} up to {len(pool)}")
        if not fits(devices):
            raise MeshError(f"{name}={population} does not split into {devices} equal shares of whole "
                            f"{'antithetic pairs' if unit == 2 else 'members'}; choose a {name} that is a "
                            f"multiple of {devices * unit}, or other devices=")
        count = devices
    elif len(processes) > 1:
        count = len(pool)
        if not fits(count):
            raise MeshError(f"{name}={population} does not split over the {count} devices of {len(processes)} "
                            f"processes; choose a multiple of {count * unit}, or set devices=")
    else:
        count = max(n for n in range(1, len(pool) + 1) if fits(n))
    share = count // len(processes)
    chosen = [d for p in processes for d in per_process[p][:share]]
    return Mesh(np.asarray(chosen), (AXIS,))


class Collectives(NamedTuple):
    """What one device's share of a generation does with the other shares: the only cross-device operations."""

    sum: Callable  # x -> the sum of x over the shares
    gather: Callable  # x -> the shares' x concatenated along the first axis, in share order
    max: Callable  # x -> the largest x of the shares
    index: Callable  # () -> this share's index


LOCAL = Collectives(sum=lambda x: x, gather=lambda x: x, max=lambda x: x, index=lambda: 0)
"""The collectives of a generation that is not split: every share is the whole (tests, one device)."""

OVER_MESH = Collectives(sum=lambda x: jax.lax.psum(x, AXIS), gather=lambda x: jax.lax.all_gather(x, AXIS, tiled=True),
                        max=lambda x: jax.lax.pmax(x, AXIS), index=lambda: jax.lax.axis_index(AXIS))
"""The collectives inside `jax.shard_map` over a population mesh."""


def replicated(mesh: Mesh) -> NamedSharding:
    """The sharding of a value every device of the mesh holds whole (the training state)."""
    return NamedSharding(mesh, PartitionSpec())


def to_host(tree):
    """A tree of replicated arrays as numpy, read from this process's own copy (works under several processes)."""
    def one(x):
        if isinstance(x, jax.Array) and not x.is_fully_addressable:
            x = x.addressable_data(0)
        return np.asarray(x)

    return jax.tree_util.tree_map(one, tree)


def is_main_process() -> bool:
    """Whether this process prints and writes the run's files (process 0)."""
    return jax.process_index() == 0

"""Where a task's MJX model lives when a run spans several processes.

MJX's `put_model` places a model on `jax.devices()[0]` when it is given no device (`mujoco/mjx/_src/io.py`,
`_resolve_impl_and_device`). Under several processes that is process 0's device: the other processes hold no data
of such arrays and cannot read them. rcnjax's own `put_model` calls name this process's device; what brax's
`mjcf.load_model` (which names none) put there is placed again by `on_this_process`. In one process both are the
same device, and nothing changes.
"""

from __future__ import annotations

import jax


def this_process_device() -> jax.Device:
    """The device a task's model is put on: this process's first (`jax.devices()[0]` in one process)."""
    return jax.local_devices()[0]


def on_this_process(sys):
    """Brax system `sys` with every array this process cannot read put again on `this_process_device()`.

    Those arrays are the ones `mjx.put_model` made from `sys.mj_model` inside `mjcf.load_model` (a brax task's
    constructor replaces what it changes with new values, which live here), so they are made again from it; the
    rest of `sys` is kept as it is. The same system in one process.
    """
    if jax.process_count() == 1:
        return sys
    from mujoco import mjx

    kept, structure = jax.tree.flatten(sys)
    # Leaf by leaf: a constructor's replacements may change static fields (Ant's `opt.solver`), not the leaves.
    again = jax.tree.leaves(sys.replace(**vars(mjx.put_model(sys.mj_model, device=this_process_device()))))
    assert len(again) == len(kept)
    unreadable = lambda x: isinstance(x, jax.Array) and not x.is_fully_addressable
    return structure.unflatten([put if unreadable(old) else old for old, put in zip(kept, again)])

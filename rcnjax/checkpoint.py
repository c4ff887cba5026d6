"""orbax save and restore of the whole training state, the last few generations and the best policy.

orbax writes each checkpoint into a temporary folder and renames it when complete, so a run killed at any moment,
mid-write included, leaves its earlier checkpoints intact and an unfinished one that is never read.
"""

from __future__ import annotations

import dataclasses
import pathlib
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp

from rcnjax.mesh import to_host


FORMAT = 2
"""The layout of the saved state: 2 since the hyperparameters became data (ES's optimiser state is optax's
`inject_hyperparams` state); checkpoints of format 1 (rcnjax up to 0680d43) hold the optimiser state without it."""
OLDEST_READER = "0680d43"
"""The newest rcnjax commit that resumes a format 1 checkpoint."""


def _saved(state) -> dict[str, Any]:
    """An algorithm's state (a flax struct) as the tree a checkpoint holds: its fields by name (or by the name its
    class's `checkpoint_names` gives a renamed field on disk), an empty carry (ES's carry=reset) left out, so
    checkpoints written before ES's state had a carry restore as they are, and the hyperparameters (`hyper`) left
    out: they come from the config."""
    names = getattr(type(state), "checkpoint_names", {})
    return {names.get(f.name, f.name): getattr(state, f.name) for f in dataclasses.fields(state)
            if f.name != "hyper" and (f.name != "carry" or getattr(state, "carry"))}


def _fields(state, saved: dict[str, Any]) -> dict[str, Any]:
    """The fields of `state`'s class from a checkpoint's tree (`_saved`'s inverse)."""
    names = {disk: name for name, disk in getattr(type(state), "checkpoint_names", {}).items()}
    return {names.get(k, k): v for k, v in saved.items()}


class CheckpointError(RuntimeError):
    """No checkpoint of a run folder can be read."""


class FormatError(CheckpointError):
    """The checkpoints were written by an rcnjax whose saved state this one does not read."""


def _manager(folder: pathlib.Path, keep: int) -> ocp.CheckpointManager:
    options = ocp.CheckpointManagerOptions(max_to_keep=keep, create=True, enable_async_checkpointing=False)
    return ocp.CheckpointManager(folder.resolve(), options=options)


class Checkpoints:
    """The checkpoints of one run folder: `checkpoints/` (last `keep` generations) and `best/` (one policy)."""

    def __init__(self, run_dir: str | pathlib.Path, keep: int = 3):
        run_dir = pathlib.Path(run_dir)
        self.last = _manager(run_dir / "checkpoints", keep)
        self.best = _manager(run_dir / "best", 1)

    def save(self, state, meta: dict[str, Any]) -> None:
        """Saves the whole state (every trial) under its newest generation number, with JSON metadata."""
        step = int(np.max(to_host(state.generation)))
        if step in self.last.all_steps():
            return
        self.last.save(step, args=ocp.args.Composite(state=ocp.args.StandardSave(_saved(state)),
                                                     meta=ocp.args.JsonSave({**meta, "format": FORMAT})))
        self.last.wait_until_finished()

    def save_best(self, policy: dict[str, Any], meta: dict[str, Any]) -> None:
        """Keeps the best policies so far: `policy` holds every trial's parameters and observation statistics
        (leading trial axis), each trial's from its own best evaluation; `meta` lists their eval_return and
        generation. Saved under the newest of those generations, or past the saved one where that is not newer
        (trials count their own generations: after an extended budget a trial behind the others may improve)."""
        newest = self.best.latest_step()
        self.best.save(max(*meta["generation"], -1 if newest is None else newest + 1),
                       args=ocp.args.Composite(policy=ocp.args.StandardSave(policy), meta=ocp.args.JsonSave(meta)),
                       force=True)
        self.best.wait_until_finished()

    def best_meta(self) -> dict[str, Any] | None:
        """Per-trial lists of the generation and eval_return of the saved best policies, or None."""
        step = self.best.latest_step()
        if step is None:
            return None
        return self.best.restore(step, args=ocp.args.Composite(meta=ocp.args.JsonRestore()))["meta"]

    def restore_best(self, template: dict[str, Any]) -> dict[str, Any]:
        """The saved best policies, shaped like `template` ({"params", "obs_stats"} with a trial axis)."""
        restored = self.best.restore(self.best.latest_step(),
                                     args=ocp.args.Composite(policy=ocp.args.StandardRestore(template)))
        return restored["policy"]

    def latest_step(self) -> int | None:
        """Generation of the newest complete checkpoint, or None."""
        return self.last.latest_step()

    def restore(self, template, step: int | None = None) -> tuple[Any, dict[str, Any]]:
        """The state (shaped like `template`; the fields a checkpoint leaves out are the template's) and metadata of
        generation `step` (default: the newest). A checkpoint of an older format raises FormatError."""
        step = self.last.latest_step() if step is None else step
        meta = self.last.restore(step, args=ocp.args.Composite(meta=ocp.args.JsonRestore()))["meta"]
        if meta.get("format", 1) != FORMAT:
            raise FormatError(
                f"{self.last.directory} holds checkpoints of format {meta.get('format', 1)}, written by an older "
                f"rcnjax (this one reads format {FORMAT}): its best policies still evaluate and plot; resume it "
                f"with rcnjax at {OLDEST_READER} (git checkout {OLDEST_READER}), or start a new run")
        restored = self.last.restore(step, args=ocp.args.Composite(state=ocp.args.StandardRestore(_saved(template))))
        return template.replace(**_fields(template, restored["state"])), meta

    def restore_readable(self, template) -> tuple[Any, dict[str, Any], int, list]:
        """The newest checkpoint that can be read: (state, meta, its step, [(step, error) of newer unreadable
        ones]). Raises CheckpointError naming the folder when none can be read. Nothing is deleted."""
        skipped = []
        for step in sorted(self.last.all_steps(), reverse=True):
            try:
                state, meta = self.restore(template, step)
                return state, meta, step, skipped
            except FormatError:
                raise
            except Exception as error:  # orbax and its JSON, tensorstore and zarr readers raise many kinds
                skipped.append((step, f"{type(error).__name__}: {str(error).splitlines()[0][:200]}"))
        raise CheckpointError(f"no readable checkpoint in {self.last.directory}: "
                              + "; ".join(f"generation {s}: {e}" for s, e in skipped))

    def restore_policy(self, which: str, trial: int = 0) -> tuple[Any, Any, dict[str, Any]]:
        """(params, obs_stats, meta) of one trial's `best` policy (falling back to `last` where none is kept) or of
        its `last` checkpoint, read as saved (host arrays), with no template: whatever algorithm trained it, and
        whatever the checkpoint's format (every format keeps `params` and `obs_stats`)."""
        from rcnjax.normalize import RunningStats

        pick = lambda tree: jax.tree_util.tree_map(lambda x: np.asarray(x[trial]), tree)
        if which == "best" and self.best.latest_step() is not None:
            saved = self.best.restore(self.best.latest_step(),
                                      args=ocp.args.Composite(policy=ocp.args.StandardRestore()))["policy"]
            meta = {k: v[trial] for k, v in self.best_meta().items()}
        else:
            step = self.last.latest_step()
            restored = self.last.restore(step, args=ocp.args.Composite(state=ocp.args.StandardRestore(),
                                                                       meta=ocp.args.JsonRestore()))
            saved, meta = restored["state"], {"generation": int(restored["state"]["generation"][trial]),
                                              **restored["meta"]}
        return pick(saved["params"]), RunningStats(**pick(saved["obs_stats"])), meta

    def close(self) -> None:
        self.last.close()
        self.best.close()

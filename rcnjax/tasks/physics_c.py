"""`physics=c`'s one engine: MuJoCo's C physics inside the XLA program, as XLA FFI targets over MuJoCo's C batch API.

The targets (`rcnjax/csrc/cphysics.cc`, built into `rcnjax/_cphysics*.so` when rcnjax is installed, or at first use
for the running MuJoCo: `library`) step a persistent `mjBatch` per model and batch size: a control step writes the
controls of the members not skipped, steps only those (`mjb_step` with ids, `frame_skip` `mj_step`s on MuJoCo's own
threads), runs `mj_rnePostConstraint` where a task reads `cfrc_ext` (`mjb_apply`), and hands back the members'
state rows and the MjData fields the task reads, as MuJoCo left them. No Python runs inside a generation.

A member's physics state is its `mjSTATE_INTEGRATION` row (positions, velocities, the solver's warm start, controls,
...) in float64; the program carries it as the raw bits of those values (uint32 pairs), and the engine's functions
take and return float64 arrays, so they run under `jax.enable_x64(True)` (`float64`): the task's observation,
reward and health are computed there too, in float64 as Gymnasium computes them, and handed on in float32.

A model is registered with the library under a key, a stable hash of its bytes, frame skip and fields, which the
program carries as an attribute: a program from the persistent compilation cache finds its model in the process
that loads it (the env registers it when it is built), never a pointer from another process.

`CPhysics` is this engine as the tasks take a physics backend (`rcnjax.tasks.physics.Physics`).
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import pathlib
import sys

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from rcnjax import cbuild
from rcnjax.cbuild import BuildError  # noqa: F401  (raised by `library`)
from rcnjax.mesh import cpu_count

STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION
"""What a member's row holds: MuJoCo's whole integration state, the warm start included."""
TARGETS = ("rcnjax_cphysics_reset_v1", "rcnjax_cphysics_step_v1")
"""The FFI targets, versioned: a change of their arguments is a new name."""
VALUE_TARGETS = ("rcnjax_cphysics_reset_v2", "rcnjax_cphysics_step_v2")
"""The targets that also take each member's model values (a model registered with model fields)."""


def _library_path() -> pathlib.Path | None:
    """The library installed with rcnjax (setup.py builds it), if any."""
    found = sorted(pathlib.Path(__file__).parents[1].glob("_cphysics*.so"))
    return found[0] if found else None


def _load(path: pathlib.Path) -> tuple[ctypes.CDLL, int]:
    """The library at `path` and the MuJoCo version it was built against."""
    lib = ctypes.CDLL(str(path))
    return lib, lib.rcnjax_cphysics_mujoco_version()


@functools.cache
def library() -> ctypes.CDLL:
    """The C physics library, loaded once, its targets registered with XLA: the installed one where it was built
    for the running MuJoCo and has every target, else one built for it now (once, into the user's cache; `rcnjax.cbuild`). BuildError
    (one line saying what to do) where it cannot be built."""
    # The library leaves MuJoCo's functions to the process: the mujoco package's libmujoco, made global first.
    for libmujoco in pathlib.Path(mujoco.__file__).parent.glob("libmujoco.so*"):
        ctypes.CDLL(str(libmujoco), mode=ctypes.RTLD_GLOBAL)
    running = mujoco.mj_version()
    installed = _library_path()
    lib, built = _load(installed) if installed is not None else (None, None)
    stale = lib is not None and not all(hasattr(lib, name) for name in (*TARGETS, *VALUE_TARGETS))
    if built != running or stale:
        target = cbuild.cached_target(_version(running))
        if not target.is_file():
            reason = ("not installed" if installed is None else "built from an older source" if stale else
                      f"built for MuJoCo {_version(built)}")
            print(f"rcnjax: building physics=c's engine for MuJoCo {_version(running)} (the installed one is "
                  f"{reason}) into {target.parent}", file=sys.stderr, flush=True)
            cbuild.compile_library(target)
        lib, built = _load(target)
    lib.rcnjax_cphysics_register.restype = ctypes.c_int
    lib.rcnjax_cphysics_register.argtypes = [ctypes.c_int64, ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p,
                                             ctypes.c_char_p, ctypes.c_int, ctypes.c_int, ctypes.c_char_p,
                                             ctypes.c_int]
    lib.rcnjax_cphysics_member_steps.restype = ctypes.c_int64
    lib.rcnjax_cphysics_member_steps.argtypes = [ctypes.c_int64]
    for name in (*TARGETS, *VALUE_TARGETS):
        if name not in _REGISTERED:  # XLA takes one handler per name for the process's life
            jax.ffi.register_ffi_target(name, jax.ffi.pycapsule(getattr(lib, name)), platform="cpu")
            _REGISTERED.add(name)
    return lib


_REGISTERED: set[str] = set()


def _version(number: int) -> str:
    return f"{number // 1_000_000}.{number // 1000 % 1000}.{number % 1000}"


def float64():
    """The context the engine's functions run in: float64 arrays traced as float64."""
    return jax.enable_x64(True)


def to_bits(x: jax.Array) -> jax.Array:
    """float64 values as uint32 pairs (exact), along the last axis (under `float64`)."""
    return jax.lax.bitcast_convert_type(x, jnp.uint32).reshape(*x.shape[:-1], -1)


def from_bits(bits: jax.Array) -> jax.Array:
    """The float64 values of `to_bits` (under `float64`)."""
    return jax.lax.bitcast_convert_type(bits.reshape(*bits.shape[:-1], -1, 2), jnp.float64)


def model_key(model: mujoco.MjModel, frame_skip: int, fields: tuple[str, ...]) -> int:
    """A stable 63-bit key of a model's bytes, its frame skip and fields: the same in every process."""
    buffer = np.zeros(mujoco.mj_sizeModel(model), np.uint8)
    mujoco.mj_saveModel(model, None, buffer)
    digest = hashlib.sha256(buffer.tobytes() + f"|{frame_skip}|{','.join(fields)}".encode()).digest()
    return int.from_bytes(digest[:8], "little") >> 1


SET_CONST_INPUTS = frozenset(mujoco.MjModel._setconst_inputs)
"""The mjModel fields mj_setConst reads: a member's own values of one are followed by its mj_setConst."""


class CEngine:
    """One model's simulations in the program: `reset` and `step` take and return members' state rows (float64, any
    leading batch axes; call them under `float64`) and the derived `fields` (MjData names) as MuJoCo left them.

    With `model_fields` (mjModel names), every member has its own values of those fields: `reset` and `step` take
    them, `values` (..., nvalue) float64 (each field flattened, in order), and step each member on its own."""

    def __init__(self, model: mujoco.MjModel, frame_skip: int, fields: tuple[str, ...], nthread: int | None = None,
                 model_fields: tuple[str, ...] = ()):
        self.model = model
        self.frame_skip = int(frame_skip)
        self.fields = tuple(fields)
        self.model_fields = tuple(model_fields)
        self.nstate = mujoco.mj_stateSize(model, STATE_SPEC)
        # where a row's xfrc_applied (nbody x 6) starts: the size of the components before it
        self.xfrc_offset = mujoco.mj_stateSize(model, int(STATE_SPEC) & (int(mujoco.mjtState.mjSTATE_XFRC_APPLIED) - 1))
        data = mujoco.MjData(model)
        self.shapes = {name: np.shape(getattr(data, name)) for name in self.fields}
        self.value_shapes = {name: np.shape(getattr(model, name)) for name in self.model_fields}
        self.key = model_key(model, self.frame_skip, self.fields + tuple(f"model.{f}" for f in self.model_fields))
        error = ctypes.create_string_buffer(512)
        set_const = bool(SET_CONST_INPUTS.intersection(self.model_fields))
        width = library().rcnjax_cphysics_register(self.key, model._address, self.frame_skip,
                                                   ",".join(self.fields).encode(), ",".join(self.model_fields).encode(),
                                                   int(set_const), nthread or cpu_count(), error, 512)
        if width < 0:
            raise RuntimeError(f"rcnjax C physics: {error.value.decode()}")
        assert width == sum(int(np.prod(s)) for s in self.shapes.values()), (width, self.shapes)
        self.width = width

    def _call(self, which: int, batch: tuple[int, ...], *args, values=None):
        if (values is None) != (not self.model_fields):
            raise ValueError("model values are given exactly where the engine has model fields")
        target, args = (TARGETS[which], args) if values is None else (VALUE_TARGETS[which], (*args, values))
        out = (jax.ShapeDtypeStruct((*batch, self.nstate), jnp.float64),
               jax.ShapeDtypeStruct((*batch, self.width), jnp.float64))
        rows, flat = jax.ffi.ffi_call(target, out, vmap_method="broadcast_all")(*args, key=np.int64(self.key))
        fields, start = {}, 0
        for name, shape in self.shapes.items():
            size = int(np.prod(shape))
            fields[name] = flat[..., start:start + size].reshape(*batch, *shape)
            start += size
        return rows, fields

    def reset(self, qpos: jax.Array, qvel: jax.Array, values: jax.Array | None = None):
        """Gymnasium's reset: the model's defaults (`mj_resetData`), these positions and velocities, `mj_forward`.
        `cfrc_ext` is zero, as after `mj_resetData` (`mj_forward` does not compute it)."""
        return self._call(0, qpos.shape[:-1], qpos.astype(jnp.float64), qvel.astype(jnp.float64), values=values)

    def step(self, rows: jax.Array, ctrl: jax.Array, skip: jax.Array, values: jax.Array | None = None):
        """One control step: `ctrl`, then `frame_skip` `mj_step`s of the members where `skip` is not set (the others'
        rows come back as given, their fields meaningless)."""
        return self._call(1, rows.shape[:-1], rows, ctrl.astype(jnp.float32), skip.astype(bool), values=values)

    def flat_values(self, values: dict[str, jax.Array]) -> jax.Array:
        """Members' model values {field: (..., *shape)} as the targets take them (..., nvalue)."""
        first = self.model_fields[0]
        batch = values[first].shape[:values[first].ndim - len(self.value_shapes[first])]
        return jnp.concatenate([values[f].reshape(*batch, -1).astype(jnp.float64) for f in self.model_fields], -1)

    def split_values(self, flat: jax.Array) -> dict[str, jax.Array]:
        """{field: (..., *shape)} of `flat_values`."""
        out, start = {}, 0
        for name, shape in self.value_shapes.items():
            size = int(np.prod(shape))
            out[name] = flat[..., start:start + size].reshape(*flat.shape[:-1], *shape)
            start += size
        return out

    @property
    def nvalue(self) -> int:
        return sum(int(np.prod(s)) for s in self.value_shapes.values())

    def qpos_qvel(self, rows: jax.Array) -> tuple[jax.Array, jax.Array]:
        """Positions and velocities in state rows (layout: time, qpos, qvel, ...)."""
        nq, nv = self.model.nq, self.model.nv
        return rows[..., 1:1 + nq], rows[..., 1 + nq:1 + nq + nv]

    def member_steps(self) -> int:
        """Control steps of single members this process has taken on this engine's model (for tests)."""
        return int(library().rcnjax_cphysics_member_steps(self.key))


def engine_failure(error: Exception) -> str | None:
    """The one-line message of an error the engine raised inside a program (a simulation MuJoCo failed, a model
    not registered), or None for any other error."""
    text = str(error)
    if "rcnjax C physics: " not in text:
        return None
    return "MuJoCo: " + " ".join(text.split("rcnjax C physics: ", 1)[-1].split())


def run(fn, *args):
    """`fn(*args)` jitted under `float64`, numpy in and out (for tests and benchmarks outside the program)."""
    with float64():
        return jax.device_get(jax.jit(fn)(*args))


class CPhysics:
    """`physics=c` as a `rcnjax.tasks.physics.Physics`: a member's state is its float64 row carried as bits
    (`to_bits`), so nothing is rounded between control steps, and the fields come in float64 (`precision`).

    With `model_fields`, each member has its own values of those mjModel fields, given at `reset` and carried in its
    state after its row (as bits too); the fields returned hold them under their names."""

    def __init__(self, model: mujoco.MjModel, frame_skip: int, fields: tuple[str, ...], nthread: int | None = None,
                 model_fields: tuple[str, ...] = ()):
        self.model, self.fields, self.model_fields = model, fields, tuple(model_fields)
        self.engine = CEngine(model, frame_skip, tuple(f for f in fields if f not in ("qpos", "qvel")), nthread,
                              self.model_fields)

    def precision(self):
        return float64()

    def _out(self, rows, fields, values):
        qpos, qvel = self.engine.qpos_qvel(rows)
        if values is None:
            return to_bits(rows), {**fields, "qpos": qpos, "qvel": qvel}
        state = jnp.concatenate([to_bits(rows), to_bits(values)], axis=-1)
        return state, {**fields, **self.engine.split_values(values), "qpos": qpos, "qvel": qvel}

    def reset(self, qpos, qvel, values=None):
        if values is None:
            return self._out(*self.engine.reset(qpos, qvel), None)
        flat = self.engine.flat_values(values)
        return self._out(*self.engine.reset(qpos, qvel, flat), flat)

    def step(self, state, action, skip):
        if not self.model_fields:
            return self._out(*self.engine.step(from_bits(state), action, skip), None)
        width = 2 * self.engine.nstate
        rows, flat = from_bits(state[..., :width]), from_bits(state[..., width:])
        return self._out(*self.engine.step(rows, action, skip, flat), flat)

    def apply_force(self, state, body: int, force):
        """The state with `force` (6: force, then torque, in world coordinates; float64) as `body`'s
        `xfrc_applied`, which the next step applies (the row holds it until it is set again)."""
        width, start = 2 * self.engine.nstate, self.engine.xfrc_offset + 6 * body
        rows = from_bits(state[..., :width]).at[..., start:start + 6].set(force)
        return jnp.concatenate([to_bits(rows), state[..., width:]], axis=-1)

    def pack(self, state, x):
        return jnp.concatenate([state, to_bits(x.astype(jnp.float64))], axis=-1)  # the row's bits, then x's

    def unpack(self, packed, x32):
        width = 2 * x32.shape[-1]
        return packed[..., :-width], from_bits(packed[..., -width:])

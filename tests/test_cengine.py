"""The C engine as XLA FFI targets over MuJoCo's C batch API: its rows and fields equal a per-member MjData loop
(post-constraint forces and skipped members included), a member's state row is all of its state, an unregistered
model or a failed simulation gives a clear error, a cached program loaded in another process gives identical rows,
and two devices under shard_map equal one."""

import os
import pathlib
import subprocess
import sys

import jax
import mujoco
import numpy as np
import pytest

from rcnjax.tasks import physics_c
from rcnjax.tasks.physics_c import CEngine, run
from rcnjax.tasks.gymnasium import TASKS, load_model

MEMBERS, STEPS = 6, 15
ROOT = pathlib.Path(__file__).resolve().parents[1]


def _engine(name):
    task = TASKS[name]
    return CEngine(load_model(task), task.frame_skip, tuple(f for f in task.fields if f not in ("qpos", "qvel")))


def _run(engine, rows, controls, skip):
    fields = []
    for ctrl in controls:
        rows, out = run(engine.step, rows, ctrl, skip)
        fields.append(out)
    return rows, fields


def _start(engine, seed=0):
    rng = np.random.default_rng(seed)
    model = engine.model
    qpos = model.qpos0 + rng.uniform(-0.1, 0.1, (MEMBERS, model.nq))
    rows, _ = run(engine.reset, qpos, rng.uniform(-0.1, 0.1, (MEMBERS, model.nv)))
    low, high = model.actuator_ctrlrange.T
    return rows, rng.uniform(low, high, (STEPS, MEMBERS, model.nu)).astype(np.float32)


@pytest.mark.parametrize("name", ["HalfCheetah-v4", "Ant-v5", "Humanoid-v4"])
def test_rows_and_fields_equal_a_loop_over_mjdata_and_skipped_members_stay(name):
    engine = _engine(name)
    rows, controls = _start(engine)
    skip = np.zeros(MEMBERS, bool)
    skip[1] = True
    out, fields = _run(engine, rows, controls, skip)
    np.testing.assert_array_equal(out[1], rows[1])  # the skipped member never moved
    # The reference: Gymnasium's loop, one MjData per member (mj_step frame_skip times, then mj_rnePostConstraint).
    model, spec = engine.model, mujoco.mjtState.mjSTATE_INTEGRATION
    for i in np.flatnonzero(~skip):
        data = mujoco.MjData(model)
        mujoco.mj_setState(model, data, rows[i], spec)
        for t in range(STEPS):
            data.ctrl[:] = controls[t, i]
            mujoco.mj_step(model, data, engine.frame_skip)
            mujoco.mj_rnePostConstraint(model, data)
            for field, values in fields[t].items():
                np.testing.assert_array_equal(values[i], getattr(data, field), err_msg=f"{field}, step {t}")
        state = np.empty(engine.nstate)
        mujoco.mj_getState(model, data, state, spec)
        np.testing.assert_array_equal(state, out[i])


@pytest.mark.parametrize("name", ["Hopper-v4", "Humanoid-v5"])
def test_a_state_row_is_all_of_a_members_state(name):
    """The members in another order (each batch slot now holding another member's history) step to the same rows:
    nothing but the row carries over, in a persistent batch (Humanoid-v5's post-constraint forces) too."""
    engine = _engine(name)
    rows, controls = _start(engine)
    skip = np.zeros(MEMBERS, bool)
    half, _ = _run(engine, rows, controls[:STEPS // 2], skip)
    whole, _ = _run(engine, half, controls[STEPS // 2:], skip)
    order = np.roll(np.arange(MEMBERS), 1)
    shuffled, _ = _run(engine, half[order], controls[STEPS // 2:, order], skip)
    np.testing.assert_array_equal(shuffled, whole[order])


def test_an_unregistered_model_and_a_failed_simulation_give_clear_errors():
    engine = _engine("Hopper-v4")
    rows, _ = _start(engine)
    stranger = CEngine.__new__(CEngine)
    stranger.__dict__.update(engine.__dict__, key=engine.key ^ 1)
    with pytest.raises(Exception, match="rcnjax C physics: no model registered under key"):
        run(stranger.step, rows, np.zeros((MEMBERS, 3), np.float32), np.zeros(MEMBERS, bool))
    # Too little arena for the contacts of a member that starts on the floor: MuJoCo raises, per member.
    xml = (ROOT / "rcnjax/assets/gymnasium/hopper.xml").read_text()
    model = mujoco.MjModel.from_xml_string(xml.replace("<compiler", '<size memory="5K"/><compiler'))
    small = CEngine(model, 4, ("xpos",), 1)
    rows, _ = run(small.reset, np.tile(model.qpos0, (3, 1)), np.zeros((3, model.nv)))
    rows = np.array(rows)
    rows[2, 2] = 0.0  # member 2 starts with its torso at the floor
    with pytest.raises(Exception, match=r"simulation\(s\) failed; member \d: mj_stackAlloc: out of memory"):
        for _ in range(20):
            rows, _ = run(small.step, rows, np.ones((3, model.nu), np.float32), np.zeros(3, bool))


def test_the_installed_library_is_built_for_this_mujoco():
    installed = physics_c._library_path()
    assert installed is not None, "setup.py did not build rcnjax/_cphysics*.so (make install builds it)"
    assert physics_c._load(installed)[1] == mujoco.mj_version()


def test_a_missing_library_is_built_at_first_use_and_without_a_compiler_says_what_to_do(monkeypatch, tmp_path):
    target = tmp_path / "cphysics.so"
    monkeypatch.setattr(physics_c, "_library_path", lambda: None)
    monkeypatch.setattr(physics_c.cbuild, "cached_target", lambda version: target)
    physics_c.library.cache_clear()
    try:
        assert physics_c.library().rcnjax_cphysics_mujoco_version() == mujoco.mj_version() and target.is_file()
        target.unlink()
        physics_c.library.cache_clear()
        monkeypatch.setattr(physics_c.cbuild, "compiler", lambda: None)
        with pytest.raises(physics_c.BuildError, match=r"^no C\+\+ compiler found .*install g\+\+ and run again"):
            physics_c.library()
    finally:
        monkeypatch.undo()
        physics_c.library.cache_clear()
        physics_c.library()


CACHED = """
import sys, numpy as np, jax
from rcnjax import compile_cache
compile_cache.enable(sys.argv[1])
from rcnjax.tasks.physics_c import CEngine, float64
from rcnjax.tasks.gymnasium import TASKS, load_model
task = TASKS["Walker2d-v4"]
engine = CEngine(load_model(task), task.frame_skip, ())
rows = np.tile(np.asarray(engine.model.qpos0), (4, 1))
reset, step = jax.jit(engine.reset), jax.jit(engine.step)
with compile_cache.count_hits() as hits, float64():
    r, _ = reset(rows, np.zeros((4, engine.model.nv)))
    for _ in range(10):
        r, _ = step(r, np.full((4, engine.model.nu), 0.3, np.float32), np.zeros(4, bool))
np.save(sys.argv[2], np.asarray(r))
print(hits[0])
"""


def test_a_cached_program_loaded_in_another_process_gives_identical_rows(tmp_path):
    def launch(out):
        done = subprocess.run([sys.executable, "-c", CACHED, str(tmp_path / "cache"), str(out)], check=True,
                              capture_output=True, text=True, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
        return int(done.stdout.strip().splitlines()[-1])

    assert launch(tmp_path / "first.npy") == 0
    assert launch(tmp_path / "second.npy") == 2  # both programs from the cache
    np.testing.assert_array_equal(np.load(tmp_path / "first.npy"), np.load(tmp_path / "second.npy"))


def test_two_devices_under_shard_map_equal_one():
    if len(jax.devices()) < 2:
        pytest.skip("needs two CPU devices (XLA_FLAGS=--xla_force_host_platform_device_count=2)")
    from jax.sharding import Mesh, PartitionSpec as P

    engine = _engine("Hopper-v4")
    rows, controls = _start(engine)
    skip = np.zeros(MEMBERS, bool)
    mesh = Mesh(np.array(jax.devices()[:2]), ("d",))
    sharded = jax.shard_map(engine.step, mesh=mesh, in_specs=(P("d"), P("d"), P("d")), out_specs=(P("d"), P("d")))
    with physics_c.float64():
        one = jax.jit(engine.step)(rows, controls[0], skip)
        two = jax.jit(sharded)(rows, controls[0], skip)
    jax.tree_util.tree_map(np.testing.assert_array_equal, jax.device_get(one), jax.device_get(two))

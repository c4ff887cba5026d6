"""The C engine on mujoco.batch: a member's state row is all of its state (a fresh engine continues it exactly, as a
resumed run does), at any thread count, and the post-constraint forces equal a per-member MjData loop's."""

import mujoco
import numpy as np
import pytest

from rcnjax.tasks.physics_c import CEngine
from rcnjax.tasks.gymnasium import TASKS, load_model

MEMBERS, STEPS = 6, 15


def _engine(name, nthread=2):
    task = TASKS[name]
    return CEngine(load_model(task), task.frame_skip, tuple(f for f in task.fields if f not in ("qpos", "qvel")),
                   nthread)


def _run(engine, rows, controls, skip):
    fields = []
    for ctrl in controls:
        rows, out = engine.step(rows, ctrl, skip)
        fields.append(out)
    return rows, fields


def _start(engine, seed=0):
    rng = np.random.default_rng(seed)
    model = engine.model
    qpos = model.qpos0 + rng.uniform(-0.1, 0.1, (MEMBERS, model.nq))
    rows, _ = engine.reset(qpos, rng.uniform(-0.1, 0.1, (MEMBERS, model.nv)))
    low, high = model.actuator_ctrlrange.T
    return rows, rng.uniform(low, high, (2 * STEPS, MEMBERS, model.nu))


@pytest.mark.parametrize("name", ["Hopper-v4", "Humanoid-v5"])
def test_a_fresh_engine_continues_a_state_row_exactly(name):
    engine = _engine(name)
    rows, controls = _start(engine)
    skip = np.zeros(MEMBERS, bool)
    skip[1] = True
    half, _ = _run(engine, rows, controls[:STEPS], skip)
    whole, whole_fields = _run(engine, half, controls[STEPS:], skip)
    resumed, resumed_fields = _run(_engine(name), half, controls[STEPS:], skip)
    np.testing.assert_array_equal(resumed, whole)
    for a, b in zip(whole_fields, resumed_fields):
        for field in a:
            np.testing.assert_array_equal(a[field][~skip], b[field][~skip])
    np.testing.assert_array_equal(whole[1], rows[1])  # the skipped member never moved


@pytest.mark.parametrize("name", ["HalfCheetah-v4", "Ant-v5"])
def test_threads_do_not_change_results_and_equal_a_loop_over_mjdata(name):
    one, two = _engine(name, nthread=1), _engine(name, nthread=2)
    rows, controls = _start(one)
    skip = np.zeros(MEMBERS, bool)
    a, a_fields = _run(one, rows, controls[:STEPS], skip)
    b, b_fields = _run(two, rows, controls[:STEPS], skip)
    np.testing.assert_array_equal(a, b)
    # The reference: Gymnasium's loop, one MjData per member (mj_step frame_skip times, then mj_rnePostConstraint).
    model, spec = one.model, mujoco.mjtState.mjSTATE_INTEGRATION
    for i in range(MEMBERS):
        data = mujoco.MjData(model)
        mujoco.mj_setState(model, data, rows[i], spec)
        for t in range(STEPS):
            data.ctrl[:] = controls[t, i]
            mujoco.mj_step(model, data, one.frame_skip)
            mujoco.mj_rnePostConstraint(model, data)
            for field, values in b_fields[t].items():
                np.testing.assert_array_equal(values[i], getattr(data, field), err_msg=f"{field}, step {t}")
        state = np.empty(one.nstate)
        mujoco.mj_getState(model, data, state, spec)
        np.testing.assert_array_equal(state, a[i])

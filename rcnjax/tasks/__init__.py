"""The tasks: `registry` builds any task by name (`make_env`) on either physics; `protocol` is the interface the
rest of rcnjax uses (light: no MuJoCo or brax); `gymnasium` defines Gymnasium's v4 and v5 tasks exactly;
`brax_on_c` runs brax's tasks on MuJoCo's C engine; `physics_c` is that engine, on `mujoco.batch.Batch`."""

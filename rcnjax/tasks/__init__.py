"""The tasks: `registry` builds any task by name (`make_env`) on any physics; `protocol` is the interface the rest
of rcnjax uses (light: no MuJoCo or brax); `physics` is the one interface of a physics backend and their registry
(`physics_c`: MuJoCo's C engine as an XLA FFI target, `physics_mjx`: MJX); `gymnasium` defines Gymnasium's v4 and
v5 tasks exactly, on any backend; `brax_pipeline` runs brax's tasks on one."""

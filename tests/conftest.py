"""Shared test set-up: two CPU devices (so the default, sharded path is the one tested), and a persistent XLA
cache so that programs compiled by one test are reused by the next."""

import os
import pathlib

# Before JAX starts a backend: two devices, and XLA's older CPU emitters, which compile this project's programs
# in about 0.6x the time (a C generation 4.0 s -> 2.3 s; measured, with equal or faster runs, and results equal to
# float rounding). CLI subprocesses inherit both.
os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=2 --xla_cpu_use_fusion_emitters=false")

import jax  # noqa: E402
import pytest  # noqa: E402

_CACHE = pathlib.Path(__file__).resolve().parent.parent / ".pytest_cache" / "xla"
jax.config.update("jax_compilation_cache_dir", str(_CACHE))
# Every program, however quick to compile or small (physics=c's compile in about a second): a test's programs
# come from the cache in the next run of the suite.
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(_CACHE))  # for CLI subprocesses


@pytest.fixture
def key():
    return jax.random.PRNGKey(0)

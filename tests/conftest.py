"""Shared test set-up: a persistent XLA cache so that programs compiled by one test are reused by the next."""

import os
import pathlib

import jax
import pytest

_CACHE = pathlib.Path(__file__).resolve().parent.parent / ".pytest_cache" / "xla"
jax.config.update("jax_compilation_cache_dir", str(_CACHE))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(_CACHE))  # for CLI subprocesses


@pytest.fixture
def key():
    return jax.random.PRNGKey(0)

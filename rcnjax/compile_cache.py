"""JAX's persistent compilation cache, on by default, so that a second launch of a configuration starts fast."""

from __future__ import annotations

import contextlib
import os
import pathlib

import jax


def default_folder() -> pathlib.Path:
    """$JAX_COMPILATION_CACHE_DIR where set, else rcnjax/jax in the user's cache folder ($XDG_CACHE_HOME or
    ~/.cache)."""
    if os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        return pathlib.Path(os.environ["JAX_COMPILATION_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or pathlib.Path.home() / ".cache"
    return pathlib.Path(base) / "rcnjax" / "jax"


def enable(setting: str | None) -> pathlib.Path | None:
    """Points JAX's persistent cache at `setting` (a folder; None: `default_folder()`; "off": no cache).

    JAX by default stores only programs that took over a second to compile and are large; here every program
    is stored. Returns the folder in use, or None when off.
    """
    from jax._src import compilation_cache

    if setting == "off":
        jax.config.update("jax_enable_compilation_cache", False)
        compilation_cache.reset_cache()
        return None
    folder = pathlib.Path(setting) if setting else default_folder()
    if jax.config.jax_compilation_cache_dir != str(folder) or not jax.config.jax_enable_compilation_cache:
        jax.config.update("jax_enable_compilation_cache", True)
        jax.config.update("jax_compilation_cache_dir", str(folder))
        compilation_cache.reset_cache()  # the cache is set up once per process, at its first compile
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)
    return folder


@contextlib.contextmanager
def count_hits():
    """Counts the persistent-cache hits of the compilations inside the block: yields a one-item list."""
    hits = [0]

    def listener(event, **kwargs):
        if event == "/jax/compilation_cache/cache_hits":
            hits[0] += 1

    jax.monitoring.register_event_listener(listener)
    try:
        yield hits
    finally:
        jax.monitoring.unregister_event_listener(listener)

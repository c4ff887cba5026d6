"""Compiling physics=c's library, `rcnjax/csrc/cphysics.cc`, against the installed MuJoCo: at install (`setup.py`
loads this file alone) and, where the installed library is missing or was built for another MuJoCo, at first use
into the user's cache. Standard library and mujoco only, so that setup.py can run it before rcnjax is installed."""

from __future__ import annotations

import hashlib
import os
import pathlib
import shutil
import subprocess

CSRC = pathlib.Path(__file__).resolve().parent / "csrc"
SOURCE = CSRC / "cphysics.cc"


class BuildError(RuntimeError):
    """The C physics library cannot be built here (one line: what is missing and what to do)."""


def compiler() -> str | None:
    return os.environ.get("CXX") or shutil.which("g++") or shutil.which("c++")


def compile_library(target: pathlib.Path) -> None:
    """Builds the library at `target` against the headers of the mujoco package this Python imports (XLA's FFI
    headers are vendored in csrc/third_party). It does not link libmujoco: the process's provides MuJoCo's
    functions. Raises BuildError."""
    import mujoco

    cxx = compiler()
    if cxx is None:
        raise BuildError("no C++ compiler found ($CXX, g++ or c++): physics=c needs one to build its engine; install "
                         "g++ and run again, or use physics=mjx")
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_name(target.name + f".{os.getpid()}.tmp")
    command = [cxx, "-O2", "-std=c++17", "-shared", "-fPIC", "-w", f"-I{CSRC / 'third_party'}",
               f"-I{pathlib.Path(mujoco.__file__).parent / 'include'}", str(SOURCE), "-o", str(partial)]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode:
        last = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise BuildError(f"building physics=c's engine failed ({cxx}: {last}); physics=mjx does not need it")
    os.replace(partial, target)  # whole or not at all: another process may load it meanwhile


def cached_target(mujoco_version: str) -> pathlib.Path:
    """Where a first use builds the library for this MuJoCo: the user's cache, named by the version and the
    source's hash."""
    base = pathlib.Path(os.environ.get("XDG_CACHE_HOME") or pathlib.Path.home() / ".cache")
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sorted(CSRC.rglob("*")) if p.is_file())).hexdigest()
    return base / "rcnjax" / "cphysics" / f"cphysics-mujoco{mujoco_version}-{digest[:12]}.so"

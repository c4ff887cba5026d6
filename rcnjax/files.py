"""Whole-file writes: a kill mid-write leaves the previous version."""

from __future__ import annotations

import os
import pathlib


def write_atomic(path: pathlib.Path, text: str) -> None:
    """Writes a whole file or nothing: a kill mid-write leaves the previous version."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)

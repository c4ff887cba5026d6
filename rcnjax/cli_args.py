"""What the entry points share: key=value argument parsing and whole-file writes."""

from __future__ import annotations

import os
import pathlib


def write_atomic(path: pathlib.Path, text: str) -> None:
    """Writes a whole file or nothing: a kill mid-write leaves the previous version."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


class ArgError(ValueError):
    """Bad command-line input; the message names the problem and the valid choices."""


def parse(words: list[str], defaults: dict[str, object], choices: dict[str, tuple] | None = None) -> dict:
    """Parses `key=value` words against `defaults` (their types set how values are read)."""
    values = dict(defaults)
    for word in words:
        key, sep, text = word.partition("=")
        if not sep:
            raise ArgError(f"expected key=value, got {word!r}; valid keys: {', '.join(defaults)}")
        if key not in defaults:
            raise ArgError(f"unknown key {key!r}; valid keys: {', '.join(defaults)}")
        default = defaults[key]
        if isinstance(default, bool):
            if text.lower() not in ("true", "false", "1", "0", "yes", "no"):
                raise ArgError(f"{key}={text!r} is not valid: expected true or false")
            values[key] = text.lower() in ("true", "1", "yes")
        elif isinstance(default, int):
            if not text.lstrip("-").isdigit():
                raise ArgError(f"{key}={text!r} is not valid: expected an integer")
            values[key] = int(text)
        else:
            values[key] = text
        if choices and key in choices and values[key] not in choices[key]:
            raise ArgError(f"{key}={text!r} is not valid; valid choices: {', '.join(choices[key])}")
    return values

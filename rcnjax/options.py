"""key=value options for every entry point: one parser over frozen dataclasses.

A field's type says how its value is read (bool: true/false/yes/no/on/off/1/0; int: 1e7 and 10_000_000 too;
float; str; Optional: none/null also), its metadata says what is valid (`choices`, `check`), and the string
literal written under it is its help. Nested dataclasses give dotted keys (`es.sigma`). A `mapping` field holds
named values given as `FIELD.NAME=VALUE` words (`sweep.es.sigma=0.01,0.02`, `es.params.std_init=0.1`); it is kept
as a sorted tuple of (name, value) pairs, so the dataclass stays hashable.
"""

from __future__ import annotations

import ast
import dataclasses
import difflib
import inspect
import math
import os
import sys
import typing
from dataclasses import field
from typing import Any


class OptionError(ValueError):
    """A bad key or value; the message names it and what would be valid."""


HELP_HINT = "--help lists them"
"""What an error says where the valid choices are too many for one line."""
_LISTED = 150
"""Choices are listed in an error while they take at most this many characters (else --help lists them)."""


def suggestions(word: str, choices) -> list[str]:
    """The choices `word` was probably meant to be: the same but for case, a dotted key whose last part it is
    (`sigma` -> `es.sigma`), or a near spelling (`hoper` -> `hopper`)."""
    choices = [str(c) for c in choices]
    same = [c for c in choices if c.lower() == word.lower() or c.rpartition(".")[2] == word]
    if same:
        return same[:3]
    by_lower = {c.lower(): c for c in choices}
    return [by_lower[m] for m in difflib.get_close_matches(word.lower(), list(by_lower), n=3, cutoff=0.75)]


def did_you_mean(word: str, choices) -> str:
    """"did you mean X?" (or "X or Y") for a near miss, else ""."""
    near = suggestions(word, choices)
    return f"did you mean {' or '.join(near)}? " if near else ""


def choices_text(word: str, choices, what: str = "valid choices") -> str:
    """What an error offers in place of `word`: a near miss, then the choices where they fit on a line."""
    listed = ", ".join(map(str, choices))
    rest = f"{what}: {listed}" if len(listed) <= _LISTED else HELP_HINT
    return f"{did_you_mean(word, choices)}{rest}"


def choice(default: Any, choices) -> Any:
    """A field that takes one of `choices`."""
    return field(default=default, metadata={"choices": tuple(choices)})


def checked(default: Any, check: str, **metadata) -> Any:
    """A field whose value must pass `check`: positive, at_least_1 (none allowed) or non_negative."""
    return field(default=default, metadata={"check": check, **metadata})


def mapping(values: str) -> Any:
    """A field of named values, `FIELD.NAME=VALUE`: `values` is "number" (one float each) or "numbers" (a list
    each: comma-separated words, or a list in a file)."""
    return field(default=(), metadata={"mapping": values})


def read_mapping(key: str, name: str, value: Any, values: str):
    """One entry of a mapping field read from a word or a file."""
    if values == "number":
        return coerce(f"{key}.{name}", value, float)
    items = value if isinstance(value, (list, tuple)) else str(value).split(",")
    if not items or any(not str(v).strip() for v in items):
        raise OptionError(f"{key}.{name}={value!r} is not valid: give one or more comma-separated numbers, none "
                          f"empty (for example {key}.{name}=0.01,0.02)")
    return tuple(coerce(f"{key}.{name}", v, float) for v in items)


_CHECKS = {
    "positive": (lambda v: v > 0, "it must be positive"),
    "at_least_1": (lambda v: v is None or v >= 1, "it must be at least 1 (or none)"),
    "non_negative": (lambda v: v >= 0, "it must not be negative"),
    "index": (lambda v: v is None or v >= 0, "it must not be negative"),
    "unit_interval": (lambda v: 0 < v <= 1, "it must be above 0 and at most 1"),
    "scale": (lambda v: 0 <= v < 1, "it must be at least 0 and below 1 (a factor in [1 - SCALE, 1 + SCALE])"),
    "episode_length": (lambda v: 1 <= v <= 1_000_000, "it must be from 1 to 1,000,000 steps"),
    "eval_episodes": (lambda v: 1 <= v <= 100_000, "it must be from 1 to 100,000"),
    "pixels": (lambda v: 16 <= v <= 4096, "it must be from 16 to 4096 pixels"),
}
_INT32_MAX = 2**31 - 1
"""Counts live in int32 arrays inside the generation."""


def leaves(cls) -> dict[str, tuple[dataclasses.Field, Any]]:
    """Dotted key -> (dataclass field, its resolved type), for every leaf field of `cls` (nested dataclasses
    flattened)."""
    hints = typing.get_type_hints(cls)
    out = {}
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(hints[f.name]):
            out.update({f"{f.name}.{k}": v for k, v in leaves(hints[f.name]).items()})
        else:
            out[f.name] = (f, hints[f.name])
    return out


def coerce(key: str, value: Any, kind: Any) -> Any:
    """`value` (a string from the command line, or a value from a file) read as type `kind`."""
    optional = typing.get_origin(kind) is typing.Union and type(None) in typing.get_args(kind)
    base = next(a for a in typing.get_args(kind) if a is not type(None)) if optional else kind
    text = str(value).strip()
    if optional and (value is None or text.lower() in ("none", "null", "")):
        return None
    expected = {bool: "true or false", int: "an integer", float: "a number", str: "a string"}[base]
    if base is bool:
        if isinstance(value, bool):
            return value
        if text.lower() in ("true", "1", "yes", "on"):
            return True
        if text.lower() in ("false", "0", "no", "off"):
            return False
    elif base in (int, float) and not isinstance(value, bool):
        try:
            number = float(text)  # accepts 1e7 and 10_000_000
        except ValueError:
            number = math.nan
        if math.isfinite(number) and base is float:
            return number
        if math.isfinite(number) and number == int(number):
            return int(number)
    else:
        return text
    raise OptionError(f"{key}={value!r} is not valid: expected {expected}")


def split_words(words: list[str], example: str = "env=hopper arch=rcn") -> dict[str, str]:
    """`key=value` words as an ordered dict; anything else is an error (which shows the command's `example`)."""
    pairs = {}
    for word in words:
        key, sep, value = word.partition("=")
        if not sep or not key:
            raise OptionError(f"expected key=value, got {word!r} (for example {example})")
        pairs[key.strip()] = value
    return pairs


def build(cls, values: dict[str, Any], extra_keys: tuple[str, ...] = ()):
    """An instance of the options dataclass `cls` from flat dotted `values` (read by their field's type), each
    dataclass constructed once (so a `__post_init__` check sees the whole); left-out keys take their defaults;
    unknown keys are an error that lists the valid ones (with `extra_keys`, keys the caller handles itself).
    A mapping field takes its entries from `FIELD.NAME` keys, over those of a `FIELD` value (pairs or a dict)."""
    fields = leaves(cls)
    mappings = {k: f.metadata["mapping"] for k, (f, _) in fields.items() if "mapping" in f.metadata}
    read, entries = {}, {k: {} for k in mappings}
    for key, value in values.items():
        owner = next((m for m in mappings if key.startswith(m + ".")), None)
        if owner is not None:
            name = key[len(owner) + 1:]
            entries[owner][name] = read_mapping(owner, name, value, mappings[owner])
        elif key in mappings:
            entries[key] = {n: read_mapping(key, n, v, mappings[key]) for n, v in _pairs(key, value)} | entries[key]
        elif key in fields:
            read[key] = coerce(key, value, fields[key][1])
        else:
            keys = [*(f"{k}.NAME" if k in mappings else k for k in fields), *extra_keys]
            raise OptionError(f"unknown key {key!r}; {choices_text(key, keys, 'valid keys')}")
    read.update({k: tuple(sorted(v.items())) for k, v in entries.items() if v or k in values})
    return _build(cls, read)


def _pairs(key: str, value: Any) -> list:
    """The (name, value) entries of a whole mapping field given at once (a dict, or pairs from a saved config)."""
    if value in ("", None):
        return []
    pairs = list(value.items()) if isinstance(value, dict) else value
    if isinstance(pairs, str) or not all(isinstance(p, (list, tuple)) and len(p) == 2 for p in pairs):
        raise OptionError(f"{key}={value!r} is not valid: {key} is a group of named values; give "
                          f"{key}.NAME=VALUE (--help lists them)")
    return pairs


def _build(cls, values: dict[str, Any]):
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(hints[f.name]):
            inner = {k.partition(".")[2]: v for k, v in values.items() if k.partition(".")[0] == f.name}
            kwargs[f.name] = _build(hints[f.name], inner)
        elif f.name in values:
            kwargs[f.name] = values[f.name]
    return cls(**kwargs)


def flatten(tree: dict, prefix: str = "") -> dict[str, Any]:
    """Nested dict -> flat dict with dotted keys."""
    out = {}
    for k, v in tree.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def check(instance) -> None:
    """Raises OptionError naming the first value that its field's metadata (choices, check) or int32 refuses."""
    values = flatten(dataclasses.asdict(instance))
    for key, (f, _) in leaves(type(instance)).items():
        value = values[key]
        if "mapping" in f.metadata:
            continue
        if isinstance(value, int) and not isinstance(value, bool) and abs(value) > _INT32_MAX:
            raise OptionError(f"{key}={value} is not valid: it must be at most {_INT32_MAX:,}")
        choices = f.metadata.get("choices")
        if choices is not None and value is not None and value not in choices:
            raise OptionError(f"{key}={value!r} is not valid; {choices_text(str(value), choices)}")
        if "check" in f.metadata:
            ok, message = _CHECKS[f.metadata["check"]]
            if not ok(value):
                raise OptionError(f"{key}={value!r} is not valid: {message}")


def parse(cls, words: list[str], example: str = "env=hopper arch=rcn"):
    """An instance of the options dataclass `cls` from `key=value` words, checked (`example`: see
    `split_words`)."""
    instance = build(cls, split_words(words, example))
    check(instance)
    return instance


def field_docs(cls, prefix: str = "") -> dict[str, str]:
    """Dotted key -> the one-line docstring written under that field (read from the source of `cls` and of the
    dataclasses it derives from; a field without source, such as one `dataclasses.make_dataclass` added, has its
    doc in its metadata's "doc"), for --help."""
    docs = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass) or "__dataclass_fields__" not in vars(klass):
            continue
        try:
            body = ast.parse(inspect.getsource(klass)).body[0].body
        except (OSError, TypeError):  # made, not written
            continue
        for node, after in zip(body, body[1:]):
            if (isinstance(node, ast.AnnAssign) and isinstance(after, ast.Expr)
                    and isinstance(after.value, ast.Constant)):
                docs[f"{prefix}{node.target.id}"] = after.value.value
    for f in dataclasses.fields(cls):
        kind = typing.get_type_hints(cls)[f.name]
        if "doc" in f.metadata:
            docs[f"{prefix}{f.name}"] = f.metadata["doc"]
        if dataclasses.is_dataclass(kind):
            docs.update(field_docs(kind, f"{prefix}{f.name}."))
    return docs


def as_dict(instance) -> dict[str, Any]:
    """An options dataclass as a nested dict of plain values, each mapping field as a {name: value} dict (its
    lists as lists)."""
    tree = {}
    for f in dataclasses.fields(instance):
        value = getattr(instance, f.name)
        if dataclasses.is_dataclass(value):
            value = as_dict(value)
        elif "mapping" in f.metadata:
            value = {k: list(v) if isinstance(v, tuple) else v for k, v in value}
        tree[f.name] = value
    return tree


HELP_WORDS = ("-h", "--help", "help")
"""Words that ask an entry point for its help."""


def print_help(text: str, cls=None) -> None:
    """Prints a command's help (`text`, then `help_lines(cls)` where given); a reader that closes the pipe early
    (`--help | head`) is not an error."""
    try:
        print("\n".join([text, *(help_lines(cls) if cls else [])]), flush=True)
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # Python's advice: no second error at exit


def help_lines(cls) -> list[str]:
    """`key=default  its docstring` for every key of the options dataclass `cls`, for --help."""
    docs, defaults = field_docs(cls), flatten(dataclasses.asdict(cls()))
    return [f"  {key}={defaults[key]}".ljust(30) + f" {docs.get(key, '')}" for key in leaves(cls)]

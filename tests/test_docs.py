"""Every command and Python block of README.md and docs/ works as written.

In the default run each shell command's words are read by its entry point's own parser (so a page cannot name a
key, a value, a config file or a Makefile target that does not exist) and each Python block compiles. Under
`make test-slow` every block runs, page by page in a fresh folder, in the order the page gives them, with two
changes said here: a training command's `timesteps=` is cut to `TIMESTEPS` where it would train longer, a `make`
target (hours of benchmarks or experiments) is checked with `make -n`, which expands it without running it, and a
`pip install` is a `--dry-run` from the repository (it resolves the extras against the index, installs nothing).
Blocks marked ```text are output, not commands. The Layout page names only files that exist.
"""

import os
import pathlib
import re
import shlex
import subprocess
import sys
import tomllib

import pytest

from rcnjax import config as config_lib
from rcnjax import options
from rcnjax.eval import EvalOptions
from rcnjax.plot import CurveOptions, RhythmOptions, SweepOptions

REPO = pathlib.Path(__file__).resolve().parents[1]
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
FENCE = re.compile(r"^( *)```(\w*)\n(.*?)^\1```", re.S | re.M)
SHELL = ("", "sh", "bash")
TIMESTEPS = 5000
"""The most timesteps a training command of a page trains in the slow run."""
EXTRAS = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["optional-dependencies"]
TARGETS = set(re.findall(r"^([\w-]+):", (REPO / "Makefile").read_text(), re.M))


def blocks(page: pathlib.Path) -> list[tuple[str, str]]:
    """(language, text) of each fenced block of a page, its indentation removed."""
    found = []
    for indent, language, text in FENCE.findall(page.read_text()):
        found.append((language, "\n".join(line[len(indent):] for line in text.splitlines()) + "\n"))
    return found


def commands(text: str) -> list[list[str]]:
    """The words of each command of a shell block (continuations joined, comments and a trailing & dropped)."""
    joined = text.replace("\\\n", " ")
    words = [shlex.split(line, comments=True) for line in joined.splitlines()]
    return [[w for w in line if w != "&"] for line in words if line]


def entry_point(words: list[str]) -> tuple[str, list[str]]:
    """(rcnjax.train, its words), (make, [target, ...]); leading VAR=value assignments skipped."""
    while words and re.match(r"^[A-Z_]+=", words[0]):
        words = words[1:]
    if words[:2] == [".venv/bin/python", "-m"] and words[2].startswith("rcnjax."):
        return words[2], words[3:]
    if words[:1] == ["make"]:
        return "make", words[1:]
    if words[:2] == ["pip", "install"]:
        return "pip", words[2:]
    raise AssertionError(f"a page's command runs something other than rcnjax or make: {' '.join(words)}")


def check_words(module: str, args: list[str]) -> None:
    """Reads a command's words as its entry point would, before it does any work."""
    if any(a in options.HELP_WORDS for a in args):
        return
    if module == "rcnjax.train":
        config_lib.from_words([a for a in args if not a.startswith("resume=")])
    elif module == "rcnjax.eval":
        options.parse(EvalOptions, args)
    elif module == "rcnjax.plot":
        kinds = {"rhythm": RhythmOptions, "sweep": SweepOptions}
        if args[:1] and args[0] in kinds:
            options.parse(kinds[args[0]], args[1:])
        else:
            options.parse(CurveOptions, [a for a in args if "=" in a])
    elif module == "pip":
        for arg in args:
            extras = re.fullmatch(r"\.(?:\[([\w,]+)\])?", arg)
            assert extras, f"pip install {arg}: a page installs rcnjax from its folder (. or .[extra,...])"
            unknown = set((extras.group(1) or "").split(",")) - set(EXTRAS) - {""}
            assert not unknown, f"pip install {arg}: no extra {', '.join(sorted(unknown))}; extras: {', '.join(EXTRAS)}"
    elif module == "make":
        target = next((a for a in args if "=" not in a), "")
        assert target in TARGETS, f"make {target}: no such target in the Makefile"
    else:
        raise AssertionError(f"no entry point {module}")


PAGE_IDS = [p.relative_to(REPO).as_posix() for p in PAGES]


@pytest.mark.parametrize("page", PAGES, ids=PAGE_IDS)
def test_every_command_of_a_page_names_real_keys_values_files_and_targets(page, monkeypatch):
    monkeypatch.chdir(REPO)  # config=FILE is relative to the repository, as the pages run from there
    for language, text in blocks(page):
        if language in SHELL:
            for words in commands(text):
                module, args = entry_point(words)
                check_words(module, args)
        elif language == "python":
            compile(text, str(page), "exec")


def test_the_readme_is_short_and_every_docs_page_is_linked_from_it():
    readme = (REPO / "README.md").read_text()
    assert len(readme.splitlines()) <= 100
    for page in PAGES[1:]:
        assert f"(docs/{page.name})" in readme, page.name


def test_the_layout_page_names_only_files_that_exist_and_every_module():
    text = (REPO / "docs" / "layout.md").read_text()
    named = set(re.findall(r"[\w/]+\.py\b", text))
    files = [p.relative_to(REPO).as_posix() for d in ("rcnjax", "benchmarks", "tests", "experiments")
             for p in (REPO / d).rglob("*.py")] + [p.name for p in REPO.glob("*.py")]
    missing = [n for n in named if not any(f == n or f.endswith("/" + n) for f in files)]
    assert not missing, missing
    modules = [p.name for p in (REPO / "rcnjax").rglob("*.py") if p.name != "__init__.py"]
    assert not [m for m in modules if m not in {n.rpartition("/")[2] for n in named}]


def _runnable(words: list[str]) -> str:
    """The command as the slow run runs it: training capped at TIMESTEPS, make only expanded."""
    module, args = entry_point(list(words))
    if module == "make":
        return shlex.join(["make", "-n", "-C", str(REPO), *args])
    if module == "pip":
        return f"(cd {shlex.quote(str(REPO))} && {shlex.join([sys.executable, '-m', 'pip', 'install', '--dry-run', '--quiet', *args])})"
    if module == "rcnjax.train" and not any(a in options.HELP_WORDS for a in args):
        given = [a for a in args if a.startswith("timesteps=")]
        budget = float(given[0].partition("=")[2]) if given else config_lib.Config.timesteps
        if budget > TIMESTEPS:
            words = [w for w in words if not w.startswith("timesteps=")] + [f"timesteps={TIMESTEPS}"]
    return shlex.join(words)


@pytest.mark.slow
@pytest.mark.parametrize("page", PAGES, ids=PAGE_IDS)
def test_every_block_of_a_page_runs(page, tmp_path):
    (tmp_path / ".venv").symlink_to(REPO / ".venv")
    (tmp_path / "experiments").symlink_to(REPO / "experiments")
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    for language, text in blocks(page):
        if language in SHELL:
            lines = ["set -e"]
            for line in text.replace("\\\n", " ").splitlines():
                background = " &" if line.split("#")[0].rstrip().endswith("&") else ""
                lines += [_runnable(words) + background for words in commands(line)]
            script = "\n".join([*lines, "wait"]) + "\n"
            done = subprocess.run(["bash", "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True,
                                  timeout=1800)
        elif language == "python":
            done = subprocess.run([sys.executable, "-c", text], cwd=tmp_path, env=env, capture_output=True,
                                  text=True, timeout=900)
        else:
            continue
        assert done.returncode == 0, f"{page.name}:\n{text}\n{done.stdout[-2000:]}\n{done.stderr[-3000:]}"

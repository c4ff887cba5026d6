"""rcnjax installs as a library: its dependencies are ranges that hold the tested set of constraints.txt, and pip
resolves them beside the newest MuJoCo and beside an older JAX (a dry run against the package index)."""

import json
import pathlib
import subprocess
import sys
import tomllib

import pytest
from packaging.requirements import Requirement

ROOT = pathlib.Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
PINNED = {Requirement(line).name.lower(): Requirement(line) for line in (ROOT / "constraints.txt").read_text().split("\n")
          if line.strip() and not line.startswith("#")}


def requirements():
    extras = [r for group, reqs in PROJECT["optional-dependencies"].items() if group != "all" for r in reqs]
    return [Requirement(r) for r in [*PROJECT["dependencies"], *extras]]


@pytest.mark.parametrize("requirement", requirements(), ids=str)
def test_each_dependency_is_a_range_holding_the_tested_version(requirement):
    operators = {spec.operator for spec in requirement.specifier}
    assert operators == {">=", "<"}, f"{requirement}: give a lower bound that was tested and an upper bound"
    pinned = PINNED[requirement.name.lower()]
    (version,) = [spec.version for spec in pinned.specifier]
    assert requirement.specifier.contains(version), f"constraints.txt's {pinned} is outside {requirement}"


@pytest.mark.parametrize("beside", ["mujoco==4.2.0", "jax==0.10.1"])
def test_pip_resolves_rcnjax_beside(beside, tmp_path):
    report = tmp_path / "report.json"
    done = subprocess.run([sys.executable, "-m", "pip", "install", "--dry-run", "--ignore-installed", "--quiet",
                           "--report", str(report), str(ROOT), beside], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    chosen = {item["metadata"]["name"].lower(): item["metadata"]["version"]
              for item in json.loads(report.read_text())["install"]}
    name, version = beside.split("==")
    assert chosen[name] == version and "rcnjax" in chosen

"""The wheel installs one import root, ``team_planner``, and no package beside it (issue 30).

The wheel is built from a copy of what it is made of (pyproject.toml, README.md, every package folder),
so setuptools' build/ and *.egg-info stay out of the checkout; offline and bounded: no index
(``--no-index``), no dependencies (``--no-deps``), the setuptools at hand (``--no-build-isolation``).
A layer by its old top-level name (``import agents``, ``import benchmarks``) is not installed:
such generic names are taken on PyPI and shadow, or are shadowed by, folders where a user stands.
"""

from __future__ import annotations

import importlib.metadata
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import team_planner

ROOT = Path(team_planner.__file__).resolve().parent.parent
PACKAGE = "team_planner"
OLD_ROOTS = ("agents", "world_model", "transport", "recorder", "team", "benchmarks")  # before they were nested
TIMEOUT_S = 180  # a step (build, venv, install, imports); each takes a few seconds
PIP = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--no-input"]


def _run(argv, **kw) -> subprocess.CompletedProcess:
    """``argv``'s run; every interpreter that imports the wheel runs with -I (no PYTHONPATH, no working
    directory or user site on sys.path), so nothing of the source tree leaks in."""
    return subprocess.run(argv, capture_output=True, text=True, timeout=TIMEOUT_S, check=False, **kw)


def _tree_modules() -> set[str]:
    return {p.relative_to(ROOT).as_posix() for p in (ROOT / PACKAGE).rglob("*.py") if "__pycache__" not in p.parts}


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("wheel")
    source = tmp / "source"
    source.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, source / name)
    for package in (p for p in ROOT.iterdir() if (p / "__init__.py").is_file()):  # tests/ too: pyproject picks
        shutil.copytree(package, source / package.name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    build = _run([*PIP, "wheel", "--no-deps", "--no-build-isolation", "--no-index", "-q", "-w", str(tmp / "dist"),
                  str(source)], cwd=tmp)  # fmt: skip
    # a setuptools before 70.1 builds wheels only with the wheel package (the test extra brings it)
    assert build.returncode == 0, build.stdout[-2000:] + build.stderr[-2000:]
    (built,) = (tmp / "dist").glob("*.whl")
    return built


def test_the_wheel_holds_one_top_level_package_and_all_of_it(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    version = importlib.metadata.version("team-planner")
    assert {n.split("/")[0] for n in names} == {PACKAGE, f"team_planner-{version}.dist-info"}
    assert {n for n in names if n.endswith(".py")} == _tree_modules(), "every module of the tree, nothing else"
    protos = {p.relative_to(ROOT).as_posix() for p in (ROOT / PACKAGE / "world_model" / "ssl").glob("*.proto")}
    assert protos and protos <= set(names), "the SSL protocols' .proto files are package data"
    top_level = [n for n in names if n.endswith(".dist-info/top_level.txt")]
    assert all(zipfile.ZipFile(wheel).read(n).decode().split() == [PACKAGE] for n in top_level)
    entry_points = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
    assert "team-planner = team_planner.cli:main" in zipfile.ZipFile(wheel).read(entry_points).decode()


def test_in_a_fresh_venv_team_planner_imports_and_the_old_names_do_not(wheel, tmp_path):
    venv = tmp_path / "venv"
    made = _run([sys.executable, "-m", "venv", "--without-pip", str(venv)])
    assert made.returncode == 0, made.stderr[-2000:]
    python = venv / "bin" / "python"
    installed = _run([*PIP, "--python", str(python), "install", "--no-deps", "--no-index", "-q", str(wheel)])
    assert installed.returncode == 0, installed.stdout[-2000:] + installed.stderr[-2000:]
    assert (venv / "bin" / "team-planner").is_file(), "the console script"
    for name in OLD_ROOTS:  # a folder of that name where the user stands must not matter either (-I: not on sys.path)
        (tmp_path / name).mkdir()
        (tmp_path / name / "__init__.py").write_text("raise ImportError('the stray folder was imported')\n")
    code = (
        "import importlib.util, sys; import team_planner; print(team_planner.__file__); "
        f"print([n for n in {OLD_ROOTS!r} if importlib.util.find_spec(n) is not None])"
    )
    found = _run([str(python), "-I", "-c", code], cwd=tmp_path)
    assert found.returncode == 0, found.stderr[-2000:]
    where, old = found.stdout.splitlines()
    assert Path(where).resolve().is_relative_to(venv.resolve()), where
    assert old == "[]", f"old top-level packages importable: {old}"
    agents = _run([str(python), "-I", "-c", "import agents"], cwd=tmp_path)
    assert agents.returncode != 0 and "No module named 'agents'" in agents.stderr


def test_every_module_of_the_wheel_imports_from_the_wheel_alone(wheel, tmp_path):
    """Unpacked beside this interpreter's dependencies: each module loads, from the wheel's files only
    (the .proto files compile from its package data), and no module reaches into the source tree."""
    target = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(target)
    code = f"""
import importlib, pkgutil, sys
sys.path.insert(0, {str(target)!r})
import team_planner
found = pkgutil.walk_packages(team_planner.__path__, "team_planner.")
names = [m.name for m in found if m.name != "team_planner.__main__"]
for name in names:
    importlib.import_module(name)
from team_planner.world_model import ssl
assert ssl.WrapperPacket and ssl.PROTO_DIR.is_relative_to({str(target)!r})
elsewhere = [n for n, m in sys.modules.items() if n.split(".")[0] == "team_planner"
             and not (getattr(m, "__file__", None) or "").startswith({str(target)!r})]
print(len(names), elsewhere)
"""
    loaded = _run([sys.executable, "-I", "-c", code], cwd=tmp_path)
    assert loaded.returncode == 0, loaded.stderr[-3000:]
    count, elsewhere = loaded.stdout.split(maxsplit=1)
    assert int(count) + 2 == len(_tree_modules()), loaded.stdout  # walk_packages names neither the root nor __main__
    assert elsewhere.strip() == "[]", f"modules loaded from outside the wheel: {elsewhere}"

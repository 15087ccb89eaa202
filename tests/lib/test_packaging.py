"""Packaging: the wheel carries every package and the bundled scenes, and works outside a checkout."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def _source_packages() -> set[str]:
    """Every Python package in the source tree, named as it is installed."""
    out = {"slrs.scenes", "slrs_app"}
    for init in (ROOT / "slrs").rglob("__init__.py"):
        out.add(".".join(init.parent.relative_to(ROOT).parts))
    for init in (ROOT / "app").rglob("__init__.py"):
        out.add(".".join(("slrs_app", *init.parent.relative_to(ROOT / "app").parts)))
    return out


def test_pyproject_lists_every_package() -> None:
    # setuptools installs only the packages listed; a new sub-package left out would be missing from the wheel.
    listed = set(PYPROJECT["tool"]["setuptools"]["packages"])
    assert listed == _source_packages(), "update [tool.setuptools] packages in pyproject.toml"


def test_the_extras_hint_names_what_pyproject_installs() -> None:
    from slrs.core.extras import EXTRAS

    declared = PYPROJECT["project"]["optional-dependencies"]
    for extra, modules in EXTRAS.items():
        names = set()
        for req in declared[extra]:
            name, _, rest = re.split(r"[<>=!~;\s]", req, maxsplit=1)[0].partition("[")
            names |= {name, *rest.rstrip("]").split(",")} - {""}
        assert set(modules) <= names, (extra, names)
    assert "slrs[app,bench,docs]" in declared["test"]  # so `bash tests/run` can build the documentation


# Runs with the optional extras made unimportable (sys.modules[name] = None makes `import` and find_spec fail).
_WITHOUT_EXTRAS = """
import contextlib, importlib, io, json, pkgutil, sys
for m in ("viser", "plotly", "matplotlib", "dask", "distributed"):
    sys.modules[m] = None
import slrs, slrs_app.main
for m in pkgutil.walk_packages(slrs.__path__, "slrs."):
    importlib.import_module(m.name)
from slrs.cli import main
out = {}
for command in ("app", "bench table1", "bench density"):
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        out[command] = [main(command.split()), err.getvalue()]
print(json.dumps(out))
"""


def test_the_library_imports_without_the_extras_and_commands_name_the_missing_one(tmp_path: Path) -> None:
    run = subprocess.run([sys.executable, "-c", _WITHOUT_EXTRAS], cwd=tmp_path, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    for command, extra in (("app", "app"), ("bench table1", "bench"), ("bench density", "bench")):
        rc, err = out[command]
        assert rc == 2 and err.count("\n") == 1 and f"pip install 'slrs[{extra}]'" in err, (command, err)


@pytest.mark.slow
def test_wheel_installs_and_builds_the_default_scene_outside_the_checkout(tmp_path: Path) -> None:
    # Build from a copy so the checkout gets no build/ or egg-info folders.
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    for name in ("slrs", "app", "scenes"):
        shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    dist = tmp_path / "dist"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(dist), str(src)],
                   check=True, cwd=tmp_path)
    (wheel,) = dist.glob("slrs-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for scene in (ROOT / "scenes").glob("*.toml"):
        assert f"slrs/scenes/{scene.name}" in names
    lessons = list((ROOT / "app" / "lessons").glob("*.toml"))
    assert lessons and all(f"slrs_app/lessons/{p.name}" in names for p in lessons)

    # The dependencies come from this environment (no downloads); slrs itself must be the wheel's.
    env_dir = tmp_path / "venv"
    venv.create(env_dir, system_site_packages=True, with_pip=True)
    py = env_dir / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "--quiet", "--no-deps", "--force-reinstall", str(wheel)],
                   check=True, cwd=tmp_path)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    where = subprocess.run(
        [str(py), "-c",
         "import slrs, slrs_app, slrs.model.scene as s; print(slrs.__file__, slrs_app.__file__, s.SCENES_DIR)"],
        check=True, cwd=tmp_path, env=env, capture_output=True, text=True).stdout.split()
    for p in where:
        assert Path(p).resolve().is_relative_to(env_dir.resolve()), f"{p} is not the wheel's copy"

    out = subprocess.run([str(env_dir / "bin" / "slrs"), "build", "--json"], cwd=tmp_path, env=env,
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["scene"] == "shelf_3x6" and summary["connected"] and summary["nodes"] > 0

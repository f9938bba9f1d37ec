"""The wheel works without the checkout: it ships the configs and the console scripts run from
a directory outside the repo (dependencies from the repo's venv, so nothing is downloaded)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

from ltl_torchrl.api import CHECKPOINTS_ENV, SOURCE_ROOT

pytestmark = pytest.mark.slow  # ~40 s: a wheel build, a venv, three torch imports


def run(*cmd, **kw) -> str:
    return subprocess.run(cmd, capture_output=True, text=True, check=True, timeout=300,
                          **kw).stdout


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, dict]:
    """``(bin dir of a fresh venv holding the wheel, env to run its scripts with)``."""
    tmp = tmp_path_factory.mktemp("packaging")
    src = tmp / "src"  # a copy, so that the build leaves nothing in the checkout
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info")
    shutil.copytree(SOURCE_ROOT / "ltl_torchrl", src / "ltl_torchrl", symlinks=True, ignore=ignore)
    shutil.copytree(SOURCE_ROOT / "configs", src / "configs")
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy(SOURCE_ROOT / name, src / name)
    run(sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
        "-w", str(tmp / "dist"), str(src))
    (wheel,) = (tmp / "dist").glob("ltl_torchrl-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert "ltl_torchrl/configs/pipeline.yaml" in names
    assert {"ltl_torchrl/trainer/__main__.py",  # the subpackages too
            "ltl_torchrl/train/parser/loop.py",
            "ltl_torchrl/train/planner/pretrain.py",
            "ltl_torchrl/train/parser/stage.py"} <= set(names)
    # one command per verb: the standalone data / eval / report stages are gone
    assert not {f"ltl_torchrl/configs/{n}.yaml" for n in ("data", "eval", "report")} & set(names)
    (entry_points,) = [n for n in names if n.endswith(".dist-info/entry_points.txt")]
    scripts = zipfile.ZipFile(wheel).read(entry_points).decode()
    for line in ("ltl-parse = ltl_torchrl.cli.parse:main", "ltl-train = ltl_torchrl.cli.app:cli",
                 "ltl-eval = ltl_torchrl.cli.eval:main", "ltl-data = ltl_torchrl.cli.data:main"):
        assert line in scripts.splitlines(), scripts
    assert any(n.endswith("licenses/LICENSE") for n in names)
    venv = tmp / "venv"
    run(sys.executable, "-m", "venv", "--without-pip", str(venv))
    py = venv / "bin" / "python"
    site = Path(run(str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])")
                .strip())
    # the repo venv's packages as a plain path: its .pth files (the editable install) stay out
    (site / "repo_venv.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    run(sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "-q",
        str(wheel))
    env = {**os.environ, CHECKPOINTS_ENV: str(SOURCE_ROOT / "checkpoints"),
           "OMP_NUM_THREADS": "1"}
    env.pop("PYTHONPATH", None)
    return venv / "bin", env


def test_the_installed_package_is_the_wheel(installed, tmp_path):
    bin_dir, env = installed
    where = run(str(bin_dir / "python"), "-c", "import ltl_torchrl; print(ltl_torchrl.__file__)",
                cwd=tmp_path, env=env)
    assert Path(where.strip()).is_relative_to(bin_dir.parent)


def test_console_scripts_run_outside_the_repo(installed, tmp_path):
    bin_dir, env = installed
    assert "JSON lines" in run(str(bin_dir / "ltl-parse"), "--help", cwd=tmp_path, env=env)
    out = run(str(bin_dir / "ltl-parse"), "eventually take the apple", cwd=tmp_path, env=env)
    assert out.splitlines()[:2] == ["F apple", "◇apple"]
    help_text = run(str(bin_dir / "ltl-train"), "--help", cwd=tmp_path, env=env)
    assert "pipeline" in help_text and "stage" in help_text
    for script in ("ltl-eval", "ltl-data"):
        assert "usage:" in run(str(bin_dir / script), "--help", cwd=tmp_path, env=env)
    for module in ("ltl_torchrl.eval", "ltl_torchrl.data", "ltl_torchrl.parse",
                   "ltl_torchrl.collectors"):  # the -m entry shims of the installed package
        assert "usage:" in run(str(bin_dir / "python"), "-m", module, "--help", cwd=tmp_path,
                               env=env)
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # nothing written where it ran

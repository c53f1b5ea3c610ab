"""The installed packages: a non-editable install of every package into a fresh prefix, run from another
directory."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from conftest import ROOT

SRC = ROOT / "src"
PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / "package.xml").is_file())


def test_installed_packages_run_from_another_directory_with_their_installed_config(tmp_path):
    """A non-editable install (what colcon build and pip install do) of the eight packages into a fresh
    prefix, run from a directory outside the checkout: the config comes from the prefix's
    share/heli_bringup/config, the run writes its bag under ./runs of that directory."""
    prefix = tmp_path / "prefix"
    copy = tmp_path / "checkout"  # pip builds in the source tree: build from a copy, leave the checkout clean
    skip = shutil.ignore_patterns("build", "*.egg-info", "__pycache__")
    shutil.copytree(SRC, copy / "src", ignore=skip)
    shutil.copytree(ROOT / "config", copy / "config")
    # --ignore-installed: never uninstall the venv's own (editable) copies of the packages
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--ignore-installed",
                        "--disable-pip-version-check", "--prefix", str(prefix),
                        *[str(copy / "src" / p) for p in PACKAGES]], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    site = next(prefix.glob("lib/python*/site-packages"))
    config = prefix / "share" / "heli_bringup" / "config"
    assert sorted(p.name for p in config.glob("*.yaml")) == sorted(p.name for p in (ROOT / "config").glob("*.yaml"))
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = dict(os.environ, PYTHONPATH=str(site))
    env.pop("HELI_CONFIG_DIR", None)
    probe = subprocess.run([sys.executable, "-c", "import heli_bringup, heli_control; from heli_bringup.paths "
                            "import config_dir; print(heli_bringup.__file__); print(heli_control.__file__); "
                            "print(config_dir())"], cwd=work, env=env, capture_output=True, text=True, timeout=60)
    files = probe.stdout.split()
    assert probe.returncode == 0 and len(files) == 3, probe.stderr
    assert all(Path(f).is_relative_to(prefix) for f in files), files
    run = subprocess.run([str(prefix / "bin" / "heli"), "run", "sim", "--lockstep", "--duration", "2", "--report"],
                         cwd=work, env=env, capture_output=True, text=True, timeout=240)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert f"config from {config}" in run.stdout
    bags = list((work / "runs").glob("*/metadata.yaml"))
    assert len(bags) == 1 and (bags[0].parent / "report" / "metrics.json").is_file()

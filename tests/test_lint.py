"""The linter (ruff, configured in ruff.toml) passes on src/ and tests/, and would see a violation."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from conftest import ROOT

RUFF = [sys.executable, "-m", "ruff", "check", "--no-cache", "--config", str(ROOT / "ruff.toml")]


def test_the_source_and_the_tests_pass_the_linter():
    r = subprocess.run([*RUFF, "src", "tests"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout[-5000:] + r.stderr[-2000:]


def test_the_linter_sees_an_unused_import_and_a_noqa_that_suppresses_nothing(tmp_path: Path):
    bad = tmp_path / "bad.py"
    bad.write_text("import os\nx = 1  # noqa: E501\n")
    r = subprocess.run([*RUFF, str(bad)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and "F401" in r.stdout and "RUF100" in r.stdout, r.stdout

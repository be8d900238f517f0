"""``ruff check`` (rules in pyproject.toml's [tool.ruff]) passes on src/, tests/, benchmarks/, tools/."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

NOT_YET_CLEAN = [
    "src/exarl/grid", "src/exarl/shedding", "src/exarl/envs", "src/exarl/plots.py", "src/exarl/progress.py",
]
"""Files with findings whose owners have not fixed them yet (listed in issue 11's report); remove a path
here once it passes."""


@pytest.mark.skipif(importlib.util.find_spec("ruff") is None, reason="needs ruff (pip install -e '.[test]')")
def test_ruff_check_passes():
    res = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--force-exclude",
                          "--extend-exclude", ",".join(NOT_YET_CLEAN), "src", "tests", "benchmarks", "tools"],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr

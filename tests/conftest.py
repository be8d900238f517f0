import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # tests.helpers importable as an env entry point


@pytest.fixture
def cli_env():
    """Environment for `exarl` subprocesses: tests.helpers importable."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH", "")]))
    return env


def pytest_configure(config):
    config.addinivalue_line("markers", "grid: needs the IEEE 39-bus env (exarl.grid, exarl.shedding)")

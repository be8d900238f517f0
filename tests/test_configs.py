"""Every shipped config loads, validates and builds its environment and policy."""

from pathlib import Path

import pytest

from exarl.config import load_config
from exarl.envs import probe_spaces

CONFIGS = sorted((Path(__file__).resolve().parents[1] / "configs").glob("*.toml"))


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_config_builds(path):
    config = load_config(path)
    policy, head = config.policy.build(*probe_spaces(config.env))
    assert policy.n_params > 0 and config.train.iterations > 0

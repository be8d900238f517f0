"""``exarl evaluate RUN --cases SET``: a trained policy and every baseline on the same faults.

The table is printed (or one JSON object with ``--json``) and saved as
``RUN_DIR/cases_<SET>.csv`` and ``.md`` (next to the policy file when given one).
"""

from __future__ import annotations

import sys
from pathlib import Path

from exarl.config import parse_value
from exarl.errors import ConfigError, ExarlError, did_you_mean
from exarl.shedding import baselines as bl
from exarl.shedding import evaluation
from exarl.shedding.env import ARGUMENTS, load_shedding
from exarl.shedding.scenarios import SETS, parse_fault, scenario_set

GRID_ENV = "exarl/IEEE39LoadShedding-v0"


def baseline_controllers() -> list:
    """The baselines every per-case table shows (the open-loop search comes on top)."""
    return [bl.NoAction(), bl.UVLSRelay(bl.NORDIC_UVLS, max_shed=bl.NORDIC_MAX_SHED, name="UVLS relay (Nordic)"),
            bl.UVLSRelay(bl.FAST_STAGES, name="UVLS relay (fast)"), bl.ShedWhileLow()]


def parse_env_overrides(items: list[str], known: dict) -> dict:
    """``KEY=VALUE`` strings (TOML values) over the env keyword arguments ``known``."""
    allowed = set(ARGUMENTS) - set(evaluation.ENV_ONLY)
    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(f"--set {item!r}: expected KEY=VALUE, e.g. --set hard_limit_s=4")
        if key not in allowed:
            raise ConfigError(f"--set {key}: not an argument of the load-shedding env"
                              + did_you_mean(key, allowed, 0.6, f"; one of {', '.join(sorted(allowed))}"))
        out[key] = parse_value(text)
    return {**known, **out}


def evaluate_cases(policy_path: str, cases: str, overrides: list[str], search: bool = True,
                   as_json: bool = False, paper_rule: bool = False) -> int:
    from exarl.api import LoadedPolicy

    policy = LoadedPolicy(policy_path)
    env = policy.meta["env"]
    if env["id"] != GRID_ENV:
        raise ConfigError(f"--cases needs a policy trained on {GRID_ENV}; {policy_path} was trained on {env['id']}")
    trained = env.get("kwargs", {})
    kwargs = parse_env_overrides(overrides, evaluation.reported_kwargs(trained) if paper_rule
                                 else evaluation.env_kwargs(trained))
    env = load_shedding(1, **kwargs).unwrapped
    scenarios = scenario_set(cases, check=env.check_scenario, sets=env.study.sets)
    controllers = [bl.PolicyController(policy)] + baseline_controllers()
    results = [r for c in controllers for r in evaluation.run(c, scenarios, kwargs)]
    if search:
        results += evaluation.best_open_loop(scenarios, kwargs)
    stem = f"cases_{cases if cases in SETS else Path(cases).stem}"
    directory = Path(policy_path) if Path(policy_path).is_dir() else Path(policy_path).parent
    title = f"{policy_path} on '{cases}' ({len(scenarios)} cases)"
    try:
        csv_path, md_path = evaluation.write(results, directory, stem, title)
    except OSError as err:
        raise ExarlError(f"cannot write the table into {directory}: {err}") from None
    if as_json:
        print(evaluation.to_json(results))
    else:
        print(evaluation.to_markdown(results, title))
        print(f"exarl: saved {csv_path} and {md_path}", file=sys.stderr)
    return 0


def plot_recovery(policy_path: str, fault: str, out: str | None = None) -> Path:
    """Fig. 3b: ``BUS:SECONDS`` fault, the policy and the baselines' voltages; PNG path."""
    from exarl.api import LoadedPolicy
    from exarl.grid.scenario import Scenario
    from exarl.shedding.figures import voltage_recovery

    bus, seconds = parse_fault(fault)
    scenario = Scenario(bus, 1.0, seconds)
    policy = LoadedPolicy(policy_path)
    if policy.meta["env"]["id"] != GRID_ENV:
        raise ConfigError(f"--recovery needs a policy trained on {GRID_ENV}")
    kwargs = evaluation.env_kwargs(policy.meta["env"].get("kwargs", {}))
    kwargs["hard_limit_ends"] = False  # the whole episode: Eq. 1's -M would end it early
    controllers = [bl.PolicyController(policy)] + baseline_controllers()
    results = [evaluation.run(c, [scenario], kwargs, traces=True)[0] for c in controllers]
    directory = Path(policy_path) if Path(policy_path).is_dir() else Path(policy_path).parent
    out = Path(out) if out else directory / f"recovery_bus{bus}_{float(seconds):g}s.png"
    return voltage_recovery(results, scenario, out)

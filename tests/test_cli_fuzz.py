"""Bad input, table-driven: every case runs ``python -m exarl.cli`` in a fresh working directory
and must end with exit code 2, exactly one line on stderr starting with ``exarl: error:`` (no
traceback) that names the culprit, and nothing created or changed in the working directory.

The cases stay on the CLI's cheap paths (Pendulum / CartPole, ``--iterations 1``, errors found
before any rollout); the few that need the IEEE 39-bus env are marked ``grid`` (they fail before
any simulation too). ``CASES`` holds them all; ``python -m pytest tests/test_cli_fuzz.py -k grid``
runs only those.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
EXARL = [sys.executable, "-m", "exarl.cli"]
GRID_ENV = "exarl/IEEE39LoadShedding-v0"


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH", "")]))
    env["OMP_NUM_THREADS"] = "1"
    env.pop("COLUMNS", None)
    return env


def _run(args: list[str], cwd: Path, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run(EXARL + args, capture_output=True, text=True, env=_env(), cwd=cwd, timeout=timeout,
                          stdin=subprocess.DEVNULL)


# -- fixtures: a few real runs, built once ------------------------------------------------------

TINY = ["--set", "env.max_episode_steps=10", "--set", "agent.n_directions=1", "--set", "policy.kind=linear",
        "--set", "train.checkpoint_every=1", "--set", "train.eval_every=0", "--set", "train.eval_episodes=1",
        "--quiet"]


@pytest.fixture(scope="module")
def fx(tmp_path_factory) -> dict[str, Path]:
    """``pend``: a 3-iteration Pendulum run (checkpoints 1..3); ``cart``: a 1-iteration CartPole run;
    ``grid``: a policy file of the IEEE 39-bus env (written directly: no simulation)."""
    base = tmp_path_factory.mktemp("fuzz-fixtures")
    for name, args in (("pend", ["--iterations", "3", "--env", "Pendulum-v1"]),
                       ("cart", ["--iterations", "1", "--env", "CartPole-v1"])):
        res = _run(["train", *args, "--out", str(base / name), *TINY], base)
        assert res.returncode == 0, res.stderr
    import gymnasium as gym

    from exarl.normalizer import ObsNormalizer
    from exarl.policies import ActionHead
    from exarl.runs import RunDir

    grid = base / "grid"
    grid.mkdir()
    shutil.copy(base / "pend" / "config.toml", grid / "config.toml")
    head = ActionHead(gym.spaces.Box(0.0, 1.0, (3,), dtype=np.float64), "clip")
    meta = {"exarl_version": "0", "env": {"id": GRID_ENV, "kwargs": {}, "max_episode_steps": 0},
            "policy": {"kind": "linear", "bias": True}, "obs_dim": 4, "action": head.spec(),
            "iteration": 0, "env_steps": 0}
    RunDir(grid).save_policy(np.zeros(15), ObsNormalizer.identity(4), meta)
    return {"pend": base / "pend", "cart": base / "cart", "grid": grid}


# -- the table ----------------------------------------------------------------------------------

Setup = Callable[[Path, dict], list]


@dataclass
class Case:
    id: str
    setup: Setup
    needle: str = ""
    """A piece of the message: the culprit it must name."""
    marks: list = field(default_factory=list)


CASES: list[Case] = []


def case(id: str, setup: Setup | list, needle: str = "", grid: bool = False) -> None:
    fn = setup if callable(setup) else (lambda w, fx, args=list(setup): list(args))
    CASES.append(Case(id, fn, needle, [pytest.mark.grid] if grid else []))


def train(*args: str) -> list[str]:
    """A cheap training command (it must fail before it creates anything)."""
    sets_iterations = "--iterations" in args or any(a.startswith("train.iterations=") for a in args)
    return ["train", *args, *([] if sets_iterations else ["--iterations", "1"]), "--quiet"]


def write(name: str, content: str | bytes) -> Callable[[Path], Path]:
    def make(w: Path) -> Path:
        path = w / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
        return path
    return make


GARBAGE = bytes(np.random.default_rng(11).integers(0, 256, 3000, dtype=np.uint8))
"""Random bytes (not UTF-8, not a zip)."""


# config files
def config_case(id: str, content: str | bytes | None, needle: str = "", *extra: str) -> None:
    def setup(w, fx):
        if content is None:
            (w / "c.toml").mkdir()
        else:
            write("c.toml", content)(w)
        return train("c.toml", *extra)
    case(f"config-{id}", setup, needle)


config_case("directory", None, "c.toml")
config_case("empty", "", "c.toml")
config_case("comments-only", "# nothing\n", "c.toml")
config_case("random-bytes", GARBAGE, "c.toml")
config_case("latin1", "[env]\nid = 'Pend\xe9'\n".encode("latin-1"), "c.toml")
config_case("truncated-table", "[agent\nnoise = 0.1\n", "invalid TOML")
config_case("truncated-value", "[agent]\nnoise = 0.\n", "invalid TOML")
config_case("truncated-string", '[env]\nid = "Pendu', "invalid TOML")
config_case("duplicate-key", "[agent]\nnoise = 0.1\nnoise = 0.2\n", "invalid TOML")
config_case("unknown-section", "[agents]\nnoise = 0.1\n", "did you mean 'agent'")
config_case("unknown-key", "[agent]\nn_direction = 4\n", "did you mean 'n_directions'")
config_case("key-outside-section", "noise = 0.1\n", "noise")
config_case("section-not-table", "agent = 3\n", "[agent]")
config_case("array-of-tables", "[[agent]]\nnoise = 0.1\n", "[agent]")
config_case("wrong-type-str", '[agent]\nnoise = "x"\n', "agent.noise")
config_case("wrong-type-float-for-int", "[agent]\nn_directions = 1.5\n", "agent.n_directions")
config_case("wrong-type-bool-for-int", "[agent]\nn_directions = true\n", "agent.n_directions")
config_case("wrong-type-hidden-int", "[policy]\nhidden = 16\n", "policy.hidden")
config_case("wrong-type-hidden-items", '[policy]\nhidden = [16, "a"]\n', "a list of int")
config_case("wrong-type-kwargs", "[env]\nkwargs = 3\n", "env.kwargs")
config_case("wrong-type-bias", "[policy]\nbias = 1\n", "policy.bias")
config_case("wrong-type-datetime", "[train]\nseed = 1979-05-27\n", "train.seed")
config_case("huge-int", "[train]\nseed = 100000000000000000000\n", "train.seed")
config_case("nan-float", "[agent]\nstep_size = nan\n", "agent.step_size")
config_case("bad-choice", '[policy]\nkind = "cnn"\n', "policy.kind")
config_case("os-system-env", '[env]\nid = "os:system"\n', "os:system")
config_case("not-an-env-entry-point", '[env]\nid = "os:getcwd"\n', "os:getcwd")
config_case("not-callable-entry-point", '[env]\nid = "math:pi"\n', "math:pi")
case("config-proc-mem", train("/proc/self/mem"), "/proc/self/mem")
case("config-missing", train("no/such.toml"), "no/such.toml")

# every numeric key: negative, NaN, infinite, huge
INT_KEYS = ["agent.n_directions", "agent.top_directions", "agent.episodes_per_candidate", "train.iterations",
            "train.max_env_steps", "train.seed", "train.eval_every", "train.eval_episodes",
            "train.checkpoint_every", "train.keep_checkpoints", "train.batch", "train.procs_per_env",
            "train.max_staleness", "train.task_size", "train.blas_threads", "env.max_episode_steps"]
FLOAT_KEYS = ["agent.step_size", "agent.noise", "agent.decay", "agent.reward_shift", "train.task_timeout_s"]
for key in INT_KEYS:
    for value in ("-1", "nan", str(10**30)):
        case(f"set-{key}={value[:6]}", train("--set", f"{key}={value}"), key)
for key in ("agent.n_directions", "agent.episodes_per_candidate", "train.batch", "train.eval_episodes",
            "train.blas_threads"):
    case(f"set-{key}=1e9", train("--set", f"{key}=1000000000"), key)
for key in FLOAT_KEYS:
    for value in ("nan", "inf", "-inf"):
        case(f"set-{key}={value}", train("--set", f"{key}={value}"), key)
for key in ("agent.step_size", "agent.noise", "agent.decay", "train.task_timeout_s"):
    case(f"set-{key}=-1", train("--set", f"{key}=-1.0"), key)
case("set-agent.kind=cma", train("--set", 'agent.kind="cma"'), "agent.kind = 'cma' must be one of ars, es")
case("set-agent.kind=3", train("--set", "agent.kind=3"), "agent.kind")
case("set-policy.hidden=[0]", train("--set", "policy.kind=mlp", "--set", "policy.hidden=[0]"), "policy.hidden")
case("set-policy.hidden=[-3]", train("--set", "policy.kind=mlp", "--set", "policy.hidden=[-3]"), "policy.hidden")
case("set-policy.hidden=[]", train("--set", "policy.kind=mlp", "--set", "policy.hidden=[]"), "policy.hidden")
case("set-policy.hidden=huge", train("--set", "policy.kind=mlp", "--set", "policy.hidden=[100000, 100000]"),
     "policy.hidden")
case("set-policy.hidden=[16,a]", train("--set", 'policy.hidden=[16,"a"]'), "expected a list of int")
case("flag-seed=-1", train("--seed", "-1"), "seed")
case("flag-iterations=-1", train("--iterations", "-1"), "iterations")
case("flag-iterations=huge", ["train", "--iterations", str(10**30)], "iterations")
case("flag-iterations=float", ["train", "--iterations", "1.5"], "--iterations")
case("flag-procs=0", train("-n", "0"), "-n 0")
case("flag-procs=-2", train("-n", "-2"), "-n -2")
case("flag-workflow", train("--workflow", "nope"), "--workflow")
case("flag-unknown", train("--nope"), "--nope")
case("no-command", [], "command")
case("unknown-command", ["trian"], "trian")
case("workflow-async-one-rank", train("--workflow", "async"), "async")

# --set syntax
case("set-no-equals", train("--set", "agent.noise"), "expected key=value")
case("set-empty", train("--set", ""), "expected key=value")
case("set-empty-key", train("--set", "=1"), "--set")
case("set-trailing-dot", train("--set", "agent.=1"), "agent.")
case("set-leading-dot", train("--set", ".noise=1"), ".noise")
case("set-double-dot", train("--set", "agent..noise=1"), "agent..noise")
case("set-section-only", train("--set", "agent=1"), "agent")
case("set-unknown-section", train("--set", "agnet.noise=1"), "did you mean 'agent'")
case("set-ambiguous", train("--set", "kind=1"), "kind")
case("set-empty-value", train("--set", "agent.noise="), "agent.noise")
case("set-unclosed-list", train("--set", "policy.hidden=[16"), "policy.hidden")
case("set-bad-table", train("--set", "env.kwargs={a=}"), "env.kwargs")
case("set-kwargs-not-table", train("--set", "env.kwargs=3"), "env.kwargs")
case("set-huge-value", train("--set", "agent.noise=" + "x" * 100_000), "agent.noise")
case("set-huge-key", train("--set", "y" * 100_000 + "=1"), "unknown config key")
case("set-bool-for-int", train("--set", "agent.n_directions=true"), "agent.n_directions")
case("set-resume-with-set", lambda w, fx: ["train", "--resume", str(fx["pend"]), "--set", "agent.noise=0.2"],
     "--resume")
case("set-resume-with-out", lambda w, fx: ["train", "--resume", str(fx["pend"]), "--out", "x"], "--out")

# environment ids and arguments
for env_id, needle in (("Pendulum-v9", "Pendulum-v9"), (":", "':'"), (":Pendulum-v1", ":Pendulum-v1"),
                       ("..:X", "..:X"), ("", "environment id"), (" ", "environment id"),
                       ("exarl/Nope-v0", "exarl/Nope-v0"), ("nosuchmodule:Env", "nosuchmodule"),
                       ("tests.helpers:NoSuchEnv", "NoSuchEnv"), ("tests.helpers:DictObsEnv", "flat Box"),
                       ("FrozenLake-v1", "FrozenLake-v1"), ("Blackjack-v1", "Blackjack-v1"),
                       ("CarRacing-v3", "CarRacing-v3"), ("Ant-v5", "Ant-v5"), ("Ant-v2", "Ant-v2"),
                       ("os:system", "os:system"), ("math:pi", "math:pi"), ("os:getcwd", "os:getcwd"),
                       ("e" * 50_000, "unknown environment id")):
    case(f"env-{env_id[:20]!r}", train("--env", env_id), needle)
for kwargs, needle in (("{step_ms=-1.0}", "step_ms"), ('{step_ms="x"}', "step_ms"), ("{min_length=0}", "min_length"),
                       ("{obs_dim=-1}", "obs_dim"), ("{obs_dim=100000000000}", "obs_dim"),
                       ("{act_dim=0}", "act_dim"), ("{nope=1}", "nope"), ("{step_ms=nan}", "step_ms"),
                       ("{min_length=5, max_length=2}", "max_length")):
    case(f"env-latency-kwargs-{kwargs}", train("--env", "exarl/Latency-v0", "--set", f"env.kwargs={kwargs}"), needle)
for kwargs, needle in (("{history=100000000}", "longer than an episode"), ("{scenarios=[]}", "no scenario"),
                       ("{t_end=1e9}", "integration steps"), ('{scenarios="/dev/null"}', "not a regular file"),
                       ('{scenarios="train-robus"}', "train-robust"),
                       ('{scenarios="train", fault_start=2.0}', "fault_start has no effect with scenarios"),
                       ('{scenarios="train", operating_points=["4load:1.1"]}', "operating_points has no effect"),
                       ("{hard_limit_s=8.0}", "hard_limit_s"), ("{max_episode_steps=1000}", "max_episode_steps"),
                       ("{hard_limit_ends=1}", "hard_limit_ends")):
    case(f"env-grid-kwargs-{kwargs}", train("--env", GRID_ENV, "--set", f"env.kwargs={kwargs}"), needle, grid=True)
case("env-gym-kwarg-unknown", train("--set", "env.kwargs={nope=1}"), "nope")
case("env-gym-kwarg-bad-value", train("--env", "LunarLanderContinuous-v3", "--set", "env.kwargs={gravity=5.0}"),
     "gravity")
case("env-gym-kwarg-wrong-type", train("--env", "LunarLanderContinuous-v3", "--set", 'env.kwargs={gravity="x"}'),
     "gravity")

# output paths
case("out-existing-file", lambda w, fx: (write("afile", "keep me")(w), train("--out", "afile"))[1], "afile")
case("out-under-a-file", lambda w, fx: (write("afile", "keep me")(w), train("--out", "afile/run"))[1], "afile")
case("out-proc", train("--out", "/proc/x"), "/proc/x")
case("out-empty", train("--out", ""), "--out")
case("out-too-long", train("--out", "n" * 300), "nnnn")
case("out-existing-run", lambda w, fx: (shutil.copytree(fx["pend"], w / "run"), train("--out", "run"))[1],
     "--resume")


# --resume: bad run directories
def copy_run(w: Path, fx: dict, name: str = "pend") -> Path:
    return Path(shutil.copytree(fx[name], w / "run"))


def resume_case(id: str, damage: Callable[[Path, dict], None], needle: str = "") -> None:
    def setup(w, fx):
        damage(copy_run(w, fx), fx)
        return ["train", "--resume", "run", "--quiet"]
    case(f"resume-{id}", setup, needle)


def ckpts(run: Path) -> list[Path]:
    return sorted((run / "checkpoints").glob("ckpt_*.npz"))


def each_ckpt(fn: Callable[[Path], None]) -> Callable[[Path, dict], None]:
    return lambda run, fx: [fn(p) for p in ckpts(run)]


case("resume-missing", ["train", "--resume", "no/such/run"], "run directory not found")
case("resume-a-file", lambda w, fx: (write("afile", "x")(w), ["train", "--resume", "afile"])[1], "afile")
case("resume-empty-dir", lambda w, fx: ((w / "e").mkdir(), ["train", "--resume", "e"])[1], "config.toml")
case("resume-empty-string", ["train", "--resume", ""], "--resume")
resume_case("no-checkpoints", lambda run, fx: shutil.rmtree(run / "checkpoints"), "no checkpoint")
resume_case("checkpoints-a-file", lambda run, fx: (shutil.rmtree(run / "checkpoints"),
                                                   (run / "checkpoints").write_text("x")), "checkpoint")
resume_case("all-truncated", each_ckpt(lambda p: os.truncate(p, 100)), "ckpt_000003.npz")
resume_case("all-empty", each_ckpt(lambda p: os.truncate(p, 0)), "ckpt_000003.npz")
resume_case("all-garbage", each_ckpt(lambda p: p.write_bytes(GARBAGE)), "ckpt_000003.npz")
resume_case("all-directories", each_ckpt(lambda p: (p.unlink(), p.mkdir())), "ckpt_000003.npz")


def _nan_theta(p: Path) -> None:
    with np.load(p) as z:
        data = dict(z)
    data["theta"] = data["theta"] * np.nan
    np.savez(p, **data)


def _drop_key(p: Path) -> None:
    with np.load(p) as z:
        data = {k: v for k, v in z.items() if k != "stats_mean"}
    np.savez(p, **data)


resume_case("all-nan-theta", each_ckpt(_nan_theta), "non-finite")
resume_case("all-missing-key", each_ckpt(_drop_key), "stats_mean")


def _other_envs_checkpoint(run: Path, fx: dict) -> None:
    for p in ckpts(run):
        p.unlink()
    shutil.copy(ckpts(fx["cart"])[-1], run / "checkpoints" / "ckpt_000009.npz")


resume_case("other-envs-checkpoint", _other_envs_checkpoint, "parameters")
resume_case("metrics-a-directory", lambda run, fx: ((run / "metrics.csv").unlink(), (run / "metrics.csv").mkdir()),
            "metrics.csv")
resume_case("config-garbage", lambda run, fx: (run / "config.toml").write_bytes(GARBAGE), "config.toml")
resume_case("config-truncated", lambda run, fx: os.truncate(run / "config.toml", 20), "config.toml")
resume_case("config-empty", lambda run, fx: os.truncate(run / "config.toml", 0), "config.toml")
resume_case("config-a-directory", lambda run, fx: ((run / "config.toml").unlink(), (run / "config.toml").mkdir()),
            "config.toml")
resume_case("config-other-env", lambda run, fx: shutil.copy(fx["cart"] / "config.toml", run / "config.toml"),
            "parameters")


# evaluate: bad policies and arguments
def run_case(command: list[str], id: str, damage: Callable[[Path, dict], None] | None, needle: str = "",
             *extra: str, name: str = "pend", grid: bool = False) -> None:
    """``exarl COMMAND...`` on a copy of a trained run (``name``), damaged first by ``damage``."""
    def setup(w, fx):
        run = copy_run(w, fx, name)
        if damage:
            damage(run, fx)
        return [command[0], "run", *command[1:], *extra]
    case(f"{command[0]}-{id}", setup, needle, grid=grid)


def eval_case(*args, **kw) -> None:
    run_case(["evaluate", "--episodes", "1"], *args, **kw)


def _rewrite_policy(**changes) -> Callable[[Path, dict], None]:
    def damage(run: Path, fx: dict) -> None:
        with np.load(run / "policy.npz") as z:
            data = dict(z)
        for key, value in changes.items():
            value = value(data) if callable(value) else value
            if value is None:
                data.pop(key)
            else:
                data[key] = value
        np.savez(run / "policy.npz", **data)
    return damage


def _meta(edit: Callable[[dict], object]) -> Callable[[dict], np.ndarray]:
    def value(data):
        meta = json.loads(str(data["meta"]))
        result = edit(meta)
        return np.array(json.dumps(meta if result is None else result))
    return value


case("evaluate-missing", ["evaluate", "no/such/run"], "policy file not found")
case("evaluate-empty-dir", lambda w, fx: ((w / "e").mkdir(), ["evaluate", "e"])[1], "policy")
case("evaluate-garbage-file", lambda w, fx: (write("p.npz", GARBAGE)(w), ["evaluate", "p.npz"])[1], "p.npz")
eval_case("truncated", lambda run, fx: os.truncate(run / "policy.npz", 100), "policy.npz")
eval_case("empty", lambda run, fx: os.truncate(run / "policy.npz", 0), "policy.npz")
eval_case("a-directory", lambda run, fx: ((run / "policy.npz").unlink(), (run / "policy.npz").mkdir()), "policy")
eval_case("short-theta", _rewrite_policy(theta=lambda d: d["theta"][:-1]), "parameters")
eval_case("nan-theta", _rewrite_policy(theta=lambda d: d["theta"] * np.nan), "non-finite")
eval_case("2d-theta", _rewrite_policy(theta=lambda d: d["theta"][None]), "theta")
eval_case("no-theta", _rewrite_policy(theta=None), "theta")
eval_case("short-normalizer", _rewrite_policy(obs_mean=lambda d: d["obs_mean"][:-1]), "obs_mean")
eval_case("meta-not-json", _rewrite_policy(meta=np.array("{not json")), "metadata")
eval_case("meta-a-list", _rewrite_policy(meta=_meta(lambda m: [1, 2])), "metadata")
eval_case("meta-no-env", _rewrite_policy(meta=_meta(lambda m: m.pop("env") and None)), "env")
eval_case("meta-no-policy", _rewrite_policy(meta=_meta(lambda m: m.pop("policy") and None)), "policy")
eval_case("meta-bad-kind", _rewrite_policy(meta=_meta(lambda m: m["policy"].update(kind="cnn"))), "cnn")
eval_case("meta-bad-obs-dim", _rewrite_policy(meta=_meta(lambda m: m.update(obs_dim="x"))), "obs_dim")
eval_case("meta-bad-action", _rewrite_policy(meta=_meta(lambda m: m.update(action={"discrete": False}))), "action")
eval_case("meta-unknown-env", _rewrite_policy(meta=_meta(lambda m: m["env"].update(id="Nope-v0"))), "Nope-v0")
eval_case("meta-bad-env-kwargs", _rewrite_policy(meta=_meta(lambda m: m["env"].update(kwargs=3))), "kwargs")
eval_case("other-env", None, "CartPole-v1", "--env", "CartPole-v1")
eval_case("other-env-discrete", None, "Pendulum-v1", "--env", "Pendulum-v1", name="cart")
eval_case("unknown-env", None, "Nope-v0", "--env", "Nope-v0")
eval_case("seed-negative", None, "--seed", "--seed", "-5")
eval_case("seed-huge", None, "--seed", "--seed", str(2**70))
eval_case("episodes-zero", None, "--episodes", "--episodes", "0")
eval_case("episodes-negative", None, "--episodes", "--episodes", "-3")
eval_case("episodes-huge", None, "--episodes", "--episodes", str(10**30))
eval_case("episodes-float", None, "--episodes", "--episodes", "2.5")
eval_case("set-without-cases", None, "--cases", "--set", "hard_limit_s=4")
eval_case("no-search-without-cases", None, "--cases", "--no-search")
eval_case("paper-rule-without-cases", None, "--cases", "--paper-rule")

# evaluate --cases (grid)
eval_case("cases-non-grid-run", None, GRID_ENV, "--cases", "train")
for id, spec, needle in (("unknown-set", "nope", "nope"), ("missing-file", "no/such.csv", "no/such.csv"),
                         ("a-directory", "adir", "adir"), ("garbage", "g.csv", "g.csv"),
                         ("empty", "e.csv", "e.csv"), ("bad-header", "h.csv", "h.csv"),
                         ("bad-value", "v.csv", "v.csv"), ("negative-duration", "n.csv", "n.csv"),
                         ("nan-duration", "nan.csv", "nan.csv"), ("fault-after-the-episode", "late.csv", "late.csv:2"),
                         ("fault-longer-than-the-episode", "long.csv", "long.csv:3"),
                         ("fault-off-the-time-grid", "grid.csv", "not a multiple of dt"),
                         ("bus-without-duration", "nodur.csv", "nodur.csv:2")):
    def setup(w, fx, spec=spec):
        copy_run(w, fx, "grid")
        (w / "adir").mkdir()
        write("g.csv", GARBAGE)(w)
        write("e.csv", "")(w)
        write("h.csv", "bus,duration\n4,0.1\n")(w)
        write("v.csv", "fault_bus,fault_duration\nfour,0.1\n")(w)
        write("n.csv", "fault_bus,fault_duration\n4,-0.1\n")(w)
        write("nan.csv", "fault_bus,fault_duration\n4,nan\n")(w)
        write("late.csv", "fault_bus,fault_duration,fault_start\n4,0.05,9.0\n")(w)
        write("long.csv", "fault_bus,fault_duration\n4,0.05\n4,9.5\n")(w)
        write("grid.csv", "fault_bus,fault_duration\n4,0.0333\n")(w)
        write("nodur.csv", "fault_bus,fault_duration\n4,\n")(w)
        return ["evaluate", "run", "--cases", spec]
    case(f"evaluate-cases-{id}", setup, needle, grid=True)
eval_case("cases-set-bad-value", None, "hard_limit_s", "--cases", "train", "--no-search", "--set", "hard_limit_s=abc",
          name="grid", grid=True)
case("evaluate-cases-no-such-bus", lambda w, fx: (copy_run(w, fx, "grid"),
                                                  write("b.csv", "fault_bus,fault_duration\n99,0.1\n")(w),
                                                  ["evaluate", "run", "--cases", "b.csv", "--no-search"])[-1],
     "99", grid=True)
eval_case("cases-set-unknown-arg", None, "nope", "--cases", "train", "--set", "nope=1", name="grid", grid=True)
eval_case("cases-set-no-equals", None, "hard_limit_s", "--cases", "train", "--set", "hard_limit_s", name="grid",
          grid=True)


# plot: bad runs and arguments
def plot_case(*args, **kw) -> None:
    run_case(["plot"], *args, **kw)


case("plot-nothing", ["plot"], "run directory")
case("plot-missing", ["plot", "garbagerun"], "garbagerun")
case("plot-a-file", lambda w, fx: (write("afile", "x")(w), ["plot", "afile"])[1], "afile")
case("plot-empty-dir", lambda w, fx: ((w / "e").mkdir(), ["plot", "e"])[1], "e")
case("plot-garbage-run", lambda w, fx: (write("garbagerun/config.toml", GARBAGE)(w),
                                        write("garbagerun/metrics.csv", GARBAGE)(w), ["plot", "garbagerun"])[-1],
     "garbagerun")
plot_case("metrics-missing", lambda run, fx: (run / "metrics.csv").unlink(), "metrics.csv")
plot_case("metrics-empty", lambda run, fx: os.truncate(run / "metrics.csv", 0), "metrics.csv")
plot_case("metrics-header-only", lambda run, fx: os.truncate(run / "metrics.csv", 50), "metrics.csv")
plot_case("metrics-garbage", lambda run, fx: (run / "metrics.csv").write_bytes(GARBAGE), "metrics.csv")
plot_case("metrics-a-directory", lambda run, fx: ((run / "metrics.csv").unlink(), (run / "metrics.csv").mkdir()),
          "metrics.csv")
plot_case("out-proc", None, "/proc/x.png", "--out", "/proc/x.png")
plot_case("out-a-directory", None, "run", "--out", "run")
plot_case("out-bad-format", None, "x.nope", "--out", "x.nope")
plot_case("out-under-missing-dir", None, "no/such", "--out", "no/such/x.png")
def _no_evals(run: Path, fx: dict) -> None:
    lines = (run / "metrics.csv").read_text().splitlines()
    at = lines[0].split(",").index("eval_return")
    rows = [line.split(",") for line in lines[1:]]
    for row in rows:
        row[at] = row[at + 1] = ""
    (run / "metrics.csv").write_text("\n".join([lines[0]] + [",".join(r) for r in rows]) + "\n")


plot_case("band-no-evals", _no_evals, "eval", "--band")
plot_case("recovery-non-grid", None, GRID_ENV, "--recovery", "15:0.1")
for spec in ("abc", "15", "15:abc", ":0.1", "15:-0.1", "15:nan", "15:inf", "1.5:0.1"):
    plot_case(f"recovery-{spec}", None, "--recovery", "--recovery", spec, name="grid", grid=True)
plot_case("recovery-no-such-bus", None, "99", "--recovery", "99:0.1", name="grid", grid=True)
plot_case("recovery-two-runs", lambda run, fx: None, "--recovery", "run", "--recovery", "15:0.1", name="grid",
          grid=True)


def scaling_case(id: str, content: str | bytes | None, needle: str = "s.csv", *extra: str) -> None:
    def setup(w, fx):
        if content is None:
            (w / "s.csv").mkdir()
        else:
            write("s.csv", content)(w)
        return ["plot", "--scaling", "s.csv", *extra]
    case(f"plot-scaling-{id}", setup, needle)


case("plot-scaling-missing", ["plot", "--scaling", "no.csv"], "no.csv")
scaling_case("a-directory", None)
scaling_case("empty", "")
scaling_case("garbage", GARBAGE)
scaling_case("header-only", "workflow,ranks,speedup,kind\n")
scaling_case("missing-column", "workflow,ranks\nsync,2\n", "speedup")
scaling_case("bad-number", "workflow,ranks,speedup,kind\nsync,two,1.9,measured\n", "two")
scaling_case("nan-speedup", "workflow,ranks,speedup,kind\nsync,2,nan,measured\n", "nan")
scaling_case("short-row", "workflow,ranks,speedup,kind\nsync,2\n", "s.csv")
scaling_case("out-proc", "workflow,ranks,speedup,kind\nsync,2,1.9,measured\n", "/proc/x.png", "--out", "/proc/x.png")
case("plot-scaling-with-run", lambda w, fx: (write("s.csv", "workflow,ranks,speedup,kind\n")(w),
                                             ["plot", "run", "--scaling", "s.csv"])[1], "--scaling")


# render: bad runs, envs that draw no frames, arguments
def render_case(*args, **kw) -> None:
    run_case(["render"], *args, **kw)


case("render-missing", ["render", "no/such/run"], "policy file not found")
case("render-nothing", ["render"], "RUN")
case("render-garbage-file", lambda w, fx: (write("p.npz", GARBAGE)(w), ["render", "p.npz"])[1], "p.npz")
render_case("truncated-policy", lambda run, fx: os.truncate(run / "policy.npz", 100), "policy.npz")
render_case("grid-env", None, "draws no frames", name="grid", grid=True)
render_case("env-without-render-mode",
            _rewrite_policy(meta=_meta(lambda m: m["env"].update(id="tests.helpers:FlakyEnv"))), "render_mode")
render_case("unknown-env", _rewrite_policy(meta=_meta(lambda m: m["env"].update(id="Nope-v0"))), "Nope-v0")
render_case("episodes-zero", None, "--episodes", "--episodes", "0")
render_case("episodes-huge", None, "--episodes", "--episodes", str(10**30))
render_case("episodes-float", None, "--episodes", "--episodes", "1.5")
render_case("seed-negative", None, "--seed", "--seed", "-1")
render_case("out-bad-format", None, "x.jpg", "--out", "x.jpg")
render_case("out-no-suffix", None, "movie", "--out", "movie")
render_case("out-a-directory", None, "run", "--out", "run")
render_case("out-under-missing-dir", None, "no/such", "--out", "no/such/x.gif")
render_case("out-empty", None, "--out", "--out", "")
render_case("out-proc", None, "/proc/x.gif", "--out", "/proc/x.gif")


# -- the test ---------------------------------------------------------------------------------

def _tree(root: Path) -> dict[str, tuple]:
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            path = Path(dirpath) / name
            st = path.lstat()
            out[str(path.relative_to(root))] = (st.st_size, st.st_mtime_ns, path.is_dir())
    return out


@pytest.fixture(scope="module")
def outcomes(request, fx, tmp_path_factory) -> dict[str, tuple]:
    """Every selected case run once, two at a time: id -> (CompletedProcess, tree before, tree after)."""
    selected = [item.callspec.params["c"] for item in request.session.items
                if getattr(item, "originalname", "") == "test_bad_input" and item.module.__name__ == __name__]

    def one(c: Case):
        work = tmp_path_factory.mktemp("case") / "work"
        work.mkdir()
        args = c.setup(work, fx)
        before = _tree(work)
        res = _run(args, work)
        return c.id, (res, before, _tree(work))

    with ThreadPoolExecutor(max_workers=2) as pool:
        return dict(pool.map(one, selected))


def test_the_table_is_big_enough():
    assert len(CASES) >= 100
    assert len({c.id for c in CASES}) == len(CASES), "case ids must be unique"


@pytest.mark.parametrize("c", [pytest.param(c, id=c.id, marks=c.marks) for c in CASES])
def test_bad_input(c: Case, outcomes):
    res, before, after = outcomes[c.id]
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert "Traceback" not in res.stderr, res.stderr[-3000:]
    assert res.returncode == 2, f"exit {res.returncode}: {res.stderr[-2000:]}"
    assert len(lines) == 1 and lines[0].startswith("exarl: error: "), res.stderr[-2000:]
    assert len(lines[0]) < 600, lines[0][:1000]
    assert c.needle in lines[0], lines[0]
    assert after == before, "the command created or changed files"

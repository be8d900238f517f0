"""Workflows: the pieces in process, then sync / async / rma under real ``mpiexec``.

MPI runs go through the command line (``exarl train -n P`` re-launches itself under mpiexec;
one test uses ``mpiexec -n P python -m exarl.cli`` directly). Every comparison is against the
in-process serial algorithm, bit for bit. No timing assertions.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import exarl
from exarl.agents.ars import Candidates
from exarl.config import load_config
from exarl.errors import ConfigError
from exarl.jobs import EvalSpec, Partial, combine
from exarl.normalizer import ObsNormalizer, RunningStats
from exarl.runs import RunDir
from exarl.workflows.base import blocks
from exarl.workflows.comm import check_launch
from exarl.workflows.dynamic import TaskSizer
from exarl.workflows.tasks import EVAL, STOP, TRAIN, Codec, split_ranges

EXARL = [sys.executable, "-m", "exarl.cli"]
HAVE_MPI = shutil.which("mpiexec") is not None and __import__("importlib").util.find_spec("mpi4py") is not None
mpi = pytest.mark.skipif(not HAVE_MPI, reason="needs mpi4py and mpiexec")

PENDULUM = ["--env", "Pendulum-v1", "--set", "env.max_episode_steps=30", "--set", "policy.hidden=[4]",
            "--set", "agent.n_directions=6", "--set", "agent.top_directions=3", "--set", "train.eval_every=2",
            "--set", "train.eval_episodes=3", "--iterations", "4", "--seed", "5", "--quiet"]
ES_CARTPOLE = [str(Path(__file__).resolve().parents[1] / "configs" / "cartpole.toml"), "--set", 'agent.kind="es"',
               "--iterations", "15", "--set", "train.eval_every=5", "--seed", "0", "--quiet"]
"""The second agent (an OpenAI-ES-style ES) on CartPole-v1, which it solves (500) in ~10 iterations."""
JITTER = ["--env", "tests.helpers:JitterEnv", "--set", "policy.kind=linear", "--set", "agent.n_directions=8",
          "--set", "agent.top_directions=4", "--set", "train.eval_every=3", "--set", "train.eval_episodes=4",
          "--iterations", "6", "--seed", "2", "--quiet"]


def exarl_cli(args, env, timeout=120, cmd=EXARL):
    return subprocess.run(cmd + args, capture_output=True, text=True, env=env, timeout=timeout)


def serial(args, out, env):
    res = exarl_cli(["train", *args, "--out", str(out)], env)
    assert res.returncode == 0, res.stderr
    return RunDir(out)


def theta(run: Path) -> np.ndarray:
    return exarl.load_policy(run).theta


def stats(run: Path) -> RunningStats:
    return RunDir(run).checkpoints.latest().state.obs_stats


def assert_same_run(a: Path, b: Path) -> None:
    np.testing.assert_array_equal(theta(a), theta(b))
    sa, sb = stats(a), stats(b)
    assert sa.count == sb.count
    np.testing.assert_array_equal(sa.mean, sb.mean)
    np.testing.assert_array_equal(sa.m2, sb.m2)
    ra, rb = RunDir(a).metrics.rows(), RunDir(b).metrics.rows()
    assert [r["return_mean"] for r in ra] == [r["return_mean"] for r in rb]
    assert [r["eval_return"] for r in ra] == [r["eval_return"] for r in rb]


# -- in process ----------------------------------------------------------------------------------
def _partial(rng, indices, d=3):
    n = len(indices)
    return Partial(np.asarray(indices), rng.standard_normal(n), rng.integers(1, 200, n),
                   rng.standard_normal((n, d)) * 1e3, rng.random((n, d)) * 1e6)


@pytest.mark.parametrize("parts", [2, 3, 5, 16])
def test_combine_is_bit_identical_for_any_split(parts):
    rng = np.random.default_rng(0)
    whole = _partial(rng, np.arange(16))
    ref = combine([whole], 16, 3)
    split = [Partial(b, whole.returns[b], whole.steps[b], whole.obs_sum[b], whole.obs_sq[b]) for b in blocks(16, parts)]
    got = combine(split[::-1], 16, 3)  # arrival order does not matter either
    np.testing.assert_array_equal(got.returns, ref.returns)
    assert got.obs_stats.count == ref.obs_stats.count
    np.testing.assert_array_equal(got.obs_stats.mean, ref.obs_stats.mean)
    np.testing.assert_array_equal(got.obs_stats.m2, ref.obs_stats.m2)


def test_merging_pooled_block_statistics_would_not_be_bit_identical():
    """Why partials carry per-candidate sums: pooled stats merged per block depend on the split."""
    rng = np.random.default_rng(1)
    obs = rng.standard_normal((64, 3)) * 1e4 + 1e3
    merged = {}
    for parts in (2, 3, 7):
        stats = RunningStats.empty(3)
        for b in blocks(64, parts):
            stats = stats.merge(RunningStats.of(obs[b]))
        merged[parts] = stats
    assert any(not np.array_equal(merged[2].m2, merged[p].m2) for p in (3, 7))


def test_combine_skips_failed_candidates_in_statistics():
    rng = np.random.default_rng(2)
    part = _partial(rng, np.arange(4))
    part.returns[1] = np.nan
    res = combine([part], 4, 3)
    assert res.obs_stats.count == part.steps[[0, 2, 3]].sum()


def test_codec_round_trips():
    codec = Codec((Candidates, EvalSpec), n_params=5, obs_dim=3)
    norm = ObsNormalizer(np.arange(3.0), np.ones(3) / 2)
    cand = Candidates(2**40 + 3, 7, np.linspace(0, 1, 5), 0.25, norm, 4, 2, 0.5, "iteration")
    kind, job, back = codec.unpack_context(codec.pack_context(TRAIN, 9, cand))
    assert (kind, job) == (TRAIN, 9) and (back.seed, back.iteration) == (cand.seed, 7)
    assert back.env_seeds == "iteration" and back.episode_seeds(range(8), 1) == cand.episode_seeds(range(8), 1)
    assert (back.noise, back.reward_shift, back.episodes, back.n_directions) == (0.25, 0.5, 2, 4)
    np.testing.assert_array_equal(back.params([0, 3, 7]), cand.params([0, 3, 7]))
    np.testing.assert_array_equal(back.normalizer.inv_std, norm.inv_std)
    ev = EvalSpec(np.ones(5), norm, 3, 11, 6, fixed_seeds=True)
    kind, job, back = codec.unpack_context(codec.pack_context(EVAL, 2, ev))
    assert kind == EVAL and back.size == 6 and back.iteration == 11 and back.fixed_seeds
    assert back.episode_seeds(range(2, 4)) == [2, 3]
    assert codec.unpack_context(codec.pack_context(STOP, -1))[0] == STOP
    part = _partial(np.random.default_rng(3), np.arange(4, 7))
    rep = codec.unpack_result(codec.pack_result(TRAIN, 9, 4, 7, 3, part, (1.0, 2.0, 3.0)))
    assert (rep.rank, rep.start, rep.stop, rep.idle_s) == (3, 4, 7, 3.0)
    np.testing.assert_array_equal(rep.partial.obs_sq, part.obs_sq)
    err = codec.unpack_result(codec.pack_error(TRAIN, 9, 4, 7, 2, "ValueError: bad ünicode"))
    assert err.status == 1 and err.error == "ValueError: bad ünicode" and err.rank == 2


def test_tasks_and_lookahead():
    assert split_ranges([(0, 5), (8, 10)], 2) == [(0, 2), (2, 4), (4, 5), (8, 10)]
    with pytest.raises(ValueError, match="pair"):
        split_ranges([(0, 6)], 3, unit=Candidates.unit)
    cand = Candidates(1, 4, np.zeros(3), 0.1, ObsNormalizer.identity(2), 2, 1, 0.0)
    later = cand.advance(2)
    assert later.iteration == 6 and later.theta is cand.theta
    same_iteration = Candidates(1, 6, np.ones(3), 0.3, cand.normalizer, 2, 1, 0.0)
    assert later.episode_seeds([0], 0) == same_iteration.episode_seeds([0], 0)


def test_task_size_grows_only_while_tasks_are_too_cheap():
    sizer = TaskSizer(base=1, largest=5, adaptive=True, min_task_s=2e-3)
    assert sizer.size == 1 and sizer.largest == 5  # nothing measured yet
    sizer.observe(4, 2e-3)  # 0.5 ms per candidate: a 2 ms task needs 4
    assert sizer.size == 4
    sizer.observe(60, 1e-3)  # nearly free: capped so every actor still gets a task
    assert sizer.size == 5
    slow = TaskSizer(base=2, largest=8, adaptive=True)
    slow.observe(2, 0.5)  # real rollouts: keep the small, balancing size
    assert slow.size == 2
    fixed = TaskSizer(base=3, largest=8, adaptive=False)  # train.task_size set
    fixed.observe(8, 1e-6)
    assert fixed.size == 3 and fixed.largest == 3
    paired = TaskSizer(base=2, largest=5, adaptive=True, unit=2)  # bounded staleness: whole +/- pairs
    paired.observe(10, 3e-3)
    assert paired.size == 6 and paired.largest == 6


def _imported(modules: str, watched: str) -> list[str]:
    """Which modules ``watched`` selects (a generator expression over ``m``) importing ``modules``
    loads. (``exarl/__init__`` imports the API eagerly, so the package is stubbed to see the
    modules' own imports.)"""
    code = ("import sys, types\n"
            f"pkg = types.ModuleType('exarl'); pkg.__path__ = [{str(Path(exarl.__file__).parent)!r}]\n"
            "sys.modules['exarl'] = pkg\n"
            f"import {modules}\n"
            f"print(sorted(m for m in sys.modules if {watched}))\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    return eval(res.stdout)


def test_launch_and_the_workflows_import_neither_the_actor_nor_an_agent():
    """Workflows move buffers: they (and the launcher) import neither the actor, gymnasium nor the
    agents; the session builds those and hands them over."""
    assert _imported("exarl.launch, exarl.workflows, exarl.workflows.tasks, exarl.workflows.sync, "
                     "exarl.workflows.dynamic, exarl.workflows.async_, exarl.workflows.rma, exarl.workflows.mpi",
                     "m in ('gymnasium', 'exarl.actor', 'exarl.envs') or m.startswith('exarl.agents')") == []


def test_no_module_below_the_trainer_imports_the_config():
    """Each component owns its settings: the config composes them, never the other way round."""
    below = ("exarl.actor, exarl.agents, exarl.envs, exarl.policies, exarl.rollout, exarl.runs, exarl.policy_file, "
             "exarl.workflows.mpi, exarl.launch")
    assert _imported(below, "m in ('exarl.config', 'exarl.trainer', 'exarl.session')") == []


@pytest.mark.parametrize("workflow,procs,ppe,needle", [
    ("async", 1, 1, "needs >= 2 MPI ranks"),
    ("rma", 1, 1, "needs >= 2 MPI ranks"),
    ("sync", 4, 3, "procs_per_env = 3 does not divide the 4 actor ranks"),
    ("async", 4, 2, "does not divide the 3 actor ranks"),
])
def test_check_launch(workflow, procs, ppe, needle):
    with pytest.raises(ConfigError, match=needle):
        check_launch(workflow, ppe, procs)


def test_staleness_needs_a_dynamic_workflow():
    with pytest.raises(ConfigError, match="max_staleness = 1 needs workflow async or rma"):
        load_config(None, ["train.max_staleness=1"])


@pytest.mark.parametrize("args,needle", [
    (["-n", "1", "--workflow", "async"], "needs >= 2 MPI ranks"),
    (["-n", "3", "--workflow", "rma", "--set", "train.procs_per_env=3"], "does not divide the 2 actor ranks"),
    (["--workflow", "rma"], "needs >= 2 MPI ranks"),  # no -n: in process
    (["-n", "2", "--set", "train.procs_per_env=0"], "procs_per_env = 0 must be >= 1"),
])
def test_bad_launch_input_is_one_line_and_exit_2(tmp_path, cli_env, args, needle):
    res = exarl_cli(["train", "--iterations", "1", "--out", str(tmp_path / "r"), *args], cli_env)
    assert res.returncode == 2, res.stderr
    assert needle in res.stderr and len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr
    assert not (tmp_path / "r").exists()


def test_missing_mpi_is_one_line_and_exit_2(tmp_path, cli_env):
    env = {**cli_env, "PATH": "/nonexistent"}
    env.pop("EXARL_MPIEXEC", None)
    res = exarl_cli(["train", "-n", "2", "--out", str(tmp_path / "r")], env)
    assert res.returncode == 2 and "no mpiexec was found" in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_in_process_run_writes_timing(tmp_path):
    run = exarl.train({"env": {"id": "Pendulum-v1", "max_episode_steps": 10}, "train": {"iterations": 2}},
                      out=tmp_path / "r")
    rows = RunDir(run.path).metrics.timing()
    assert [(r["iteration"], r["rank"], r["role"]) for r in rows] == [(1, 0, "learner+actor"), (2, 0, "learner+actor")]
    assert all(0 < r["utilization"] <= 1 for r in rows)


# -- under mpiexec -----------------------------------------------------------------------------------
@mpi
def test_sync_is_bit_identical_for_any_number_of_ranks(tmp_path, cli_env):
    ref = serial(PENDULUM, tmp_path / "p1", cli_env).path
    direct = ["mpiexec", "-n", "2", sys.executable, "-m", "exarl.cli"]  # mpiexec exarl train: ranks detected
    res = exarl_cli(["train", *PENDULUM, "--out", str(tmp_path / "p2")], cli_env, cmd=direct)
    assert res.returncode == 0, res.stderr
    assert res.stderr.count("exarl: run directory") == 1  # only rank 0 speaks
    res = exarl_cli(["train", *PENDULUM, "--out", str(tmp_path / "p4"), "-n", "4"], cli_env)
    assert res.returncode == 0, res.stderr
    for p in ("p2", "p4"):
        assert_same_run(ref, tmp_path / p)
    rows = RunDir(tmp_path / "p4").metrics.timing()
    assert sorted({r["rank"] for r in rows}) == [0, 1, 2, 3] and len(rows) == 4 * 4
    assert {r["role"] for r in rows} == {"learner+actor", "actor"}
    assert all(r["rollout_s"] > 0 for r in rows)


@mpi
@pytest.mark.parametrize("workflow,procs", [("async", 3), ("rma", 4)])
def test_dynamic_workflows_match_the_serial_algorithm(tmp_path, cli_env, workflow, procs):
    ref = serial(JITTER, tmp_path / "serial", cli_env).path
    res = exarl_cli(["train", *JITTER, "--out", str(tmp_path / workflow), "-n", str(procs), "--workflow", workflow,
                     "--set", "train.task_size=1"], cli_env)
    assert res.returncode == 0, res.stderr
    assert_same_run(ref, tmp_path / workflow)
    roles = {r["rank"]: r["role"] for r in RunDir(tmp_path / workflow).metrics.timing()}
    assert roles[0] == "learner" and len(roles) == procs


@mpi
def test_the_es_agent_trains_cartpole_to_500_under_every_workflow(tmp_path, cli_env):
    """The second agent uses the protocol only: each workflow runs it unchanged, bit for bit the
    serial run, which reaches the 500 limit."""
    ref = serial(ES_CARTPOLE, tmp_path / "serial", cli_env).path
    assert [r["eval_return"] for r in RunDir(ref).metrics.rows() if r["eval_return"] is not None][-1] == 500.0
    for workflow, procs in (("sync", 2), ("async", 3), ("rma", 3)):
        res = exarl_cli(["train", *ES_CARTPOLE, "--out", str(tmp_path / workflow), "-n", str(procs),
                         "--workflow", workflow], cli_env)
        assert res.returncode == 0, res.stderr
        assert_same_run(ref, tmp_path / workflow)
        assert RunDir(tmp_path / workflow).metrics.rows()[-1]["eval_return"] == 500.0


@mpi
def test_waits_poll_when_bells_are_off(tmp_path, cli_env):
    ref = serial(JITTER, tmp_path / "serial", cli_env).path
    res = exarl_cli(["train", *JITTER, "--out", str(tmp_path / "async"), "-n", "3", "--workflow", "async",
                     "--set", "train.task_size=1"], {**cli_env, "EXARL_BELLS": "0"})
    assert res.returncode == 0, res.stderr
    assert_same_run(ref, tmp_path / "async")


@mpi
def test_rma_claims_every_task_exactly_once_under_random_delays(tmp_path, cli_env):
    """Six ranks race for single-candidate tasks with random step delays (and bounded staleness,
    which closes and re-posts jobs). A task handed out twice raises in the learner; one skipped
    never completes its iteration (the run would hang and time out); every iteration must count
    exactly 2N candidates' steps."""
    args = [*JITTER, "--iterations", "12", "--set", "env.kwargs={max_ms=2.0}", "--set", "train.eval_every=4"]
    res = exarl_cli(["train", *args, "--out", str(tmp_path / "rma"), "-n", "6", "--workflow", "rma",
                     "--set", "train.task_size=2", "--set", "train.max_staleness=2"], cli_env, timeout=90)
    assert res.returncode == 0, res.stderr
    ref = serial(args, tmp_path / "serial", cli_env)
    steps = [r["env_steps"] for r in RunDir(tmp_path / "rma").metrics.rows()]
    assert steps == [r["env_steps"] for r in ref.metrics.rows()]  # lengths are seed-determined
    assert RunDir(tmp_path / "rma").metrics.rows()[-1]["iteration"] == 12


@mpi
@pytest.mark.parametrize("workflow,procs", [("sync", 4), ("rma", 5)])
def test_procs_per_env_hands_the_group_communicator_to_the_env(tmp_path, cli_env, workflow, procs):
    args = ["--env", "tests.helpers:GroupEnv", "--set", "policy.kind=linear", "--iterations", "3", "--quiet",
            "--set", "train.eval_every=2", "--set", "train.procs_per_env=2"]
    res = exarl_cli(["train", *args, "--out", str(tmp_path / "g"), "-n", str(procs), "--workflow", workflow], cli_env,
                    timeout=90)
    assert res.returncode == 0, res.stderr
    s = stats(tmp_path / "g")
    assert s.mean[1] == 3.0 and s.m2[1] == 0.0  # allreduce of group ranks 1 + 2, at every state
    assert s.count == 3 * 8 * 6  # 3 iterations x 8 candidates x 6 observed states


@mpi
def test_resume_after_sigkill_of_the_whole_job_ends_like_uninterrupted(tmp_path, cli_env):
    args = ["--env", "exarl/Latency-v0", "--set", "env.kwargs={step_ms=2.0,min_length=10,max_length=30}",
            "--set", "policy.kind=linear", "--set", "agent.n_directions=4", "--set", "train.eval_every=0",
            "--set", "train.checkpoint_every=2", "--iterations", "14", "--seed", "3", "--quiet"]
    ref = serial(args, tmp_path / "full", cli_env).path
    part = tmp_path / "part"
    proc = subprocess.Popen(EXARL + ["train", *args, "--out", str(part), "-n", "3"], env=cli_env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 60
    while time.time() < deadline and len(list((part / "checkpoints").glob("ckpt_*.npz"))
                                         if (part / "checkpoints").exists() else []) < 2:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    done = RunDir(part).checkpoints.latest().state.iteration
    assert 0 < done < 14
    res = exarl_cli(["train", "--resume", str(part), "--quiet", "-n", "3"], cli_env)
    assert res.returncode == 0, res.stderr
    assert_same_run(ref, part)


@mpi
@pytest.mark.parametrize("workflow,mode,needle", [
    ("sync", "raise", "rank 2 failed on iteration"),
    ("async", "raise", "rank 2 failed on iteration"),
    ("rma", "hang", "rank 2 did not finish iteration"),
])
def test_failing_actor_stops_the_run_naming_rank_and_task(tmp_path, cli_env, workflow, mode, needle):
    args = ["--env", "tests.helpers:FailingEnv", "--set", f'env.kwargs={{fail_rank=2,fail_at=40,mode="{mode}"}}',
            "--set", "policy.kind=linear", "--set", "train.eval_every=0", "--set", "train.checkpoint_every=1",
            "--set", "train.task_timeout_s=2", "--iterations", "50", "--quiet"]
    res = exarl_cli(["train", *args, "--out", str(tmp_path / "r"), "-n", "3", "--workflow", workflow], cli_env,
                    timeout=60)
    assert res.returncode == 1, res.stderr
    line = next(text for text in res.stderr.splitlines() if text.startswith("exarl: error:"))
    assert needle in line and "candidates" in line and "--resume" in line
    state = RunDir(tmp_path / "r").checkpoints.latest().state
    assert 0 < state.iteration < 50 and np.isfinite(state.theta).all()


@mpi
def test_actor_killed_outright_ends_the_job(tmp_path, cli_env):
    args = ["--env", "tests.helpers:FailingEnv", "--set", 'env.kwargs={fail_rank=1,fail_at=40,mode="die"}',
            "--set", "policy.kind=linear", "--set", "train.eval_every=0", "--iterations", "50", "--quiet"]
    res = exarl_cli(["train", *args, "--out", str(tmp_path / "r"), "-n", "3", "--workflow", "async"], cli_env,
                    timeout=60)
    assert res.returncode not in (0, 1, 2, 130)
    line = next(text for text in res.stderr.splitlines() if text.startswith("exarl: error:"))
    assert "rank 1 (actor, pid" in line and "iteration" in line and "candidates" in line, line
    assert f"--resume {tmp_path / 'r'}" in line


@mpi
def test_bad_input_under_direct_mpiexec_is_reported_once(tmp_path, cli_env):
    direct = ["mpiexec", "-n", "3", sys.executable, "-m", "exarl.cli"]
    res = exarl_cli(["train", "--set", "train.procs_per_env=2", "--out", str(tmp_path / "r")], cli_env, cmd=direct)
    assert res.returncode == 2
    assert res.stderr.count("procs_per_env = 2 does not divide the 3 actor ranks") == 1

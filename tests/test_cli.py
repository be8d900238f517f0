"""The `exarl` command end to end, in subprocesses, as a user runs it."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import exarl

EXARL = [sys.executable, "-m", "exarl.cli"]


def run(args, env, **kw):
    return subprocess.run(EXARL + args, capture_output=True, text=True, env=env, timeout=300, **kw)


def test_train_evaluate_plot_on_the_default(tmp_path, cli_env):
    out = tmp_path / "run"
    res = run(["train", "--iterations", "4", "--seed", "1", "--out", str(out),
               "--set", "env.max_episode_steps=60", "--set", "train.eval_every=2"], cli_env)
    assert res.returncode == 0, res.stderr
    assert str(out) in res.stderr
    for name in ["config.toml", "metrics.csv", "policy.npz", "learning_curve.png"]:
        assert (out / name).is_file(), name
    assert list((out / "checkpoints").glob("ckpt_*.npz"))
    header = (out / "metrics.csv").read_text().splitlines()[0].split(",")
    for col in ["iteration", "env_steps", "wall_time_s", "return_mean", "return_max", "eval_return"]:
        assert col in header
    ev = run(["evaluate", str(out), "--episodes", "3", "--json"], cli_env)
    assert ev.returncode == 0, ev.stderr
    result = json.loads(ev.stdout)
    assert result["episodes"] == 3 and len(result["returns"]) == 3
    assert result["mean"] == pytest.approx(np.mean(result["returns"]))
    table = run(["evaluate", str(out / "policy.npz"), "--episodes", "2"], cli_env)
    assert table.returncode == 0 and "mean" in table.stdout
    png = tmp_path / "both.png"
    pl = run(["plot", str(out), str(out), "--out", str(png)], cli_env)
    assert pl.returncode == 0 and png.stat().st_size > 1000


def test_the_default_run_solves_its_task_and_its_last_line_says_so(tmp_path, cli_env):
    res = run(["train", "--out", str(tmp_path / "r"), "--quiet"], cli_env)
    assert res.returncode == 0, res.stderr
    last = res.stderr.strip().splitlines()[-1]
    assert last.startswith("exarl: eval 500.0 ± 0.0 (5 episodes), a random policy ") and "on the same starts" in last
    assert last.endswith(": solved (CartPole-v1 counts 475 as solved)")


def test_cartpole_discrete_trains(tmp_path, cli_env):
    out = tmp_path / "cp"
    res = run(["train", "configs/cartpole.toml", "--out", str(out), "--seed", "0", "--quiet"], cli_env,
              cwd=os.path.dirname(os.path.dirname(__file__)))
    assert res.returncode == 0, res.stderr
    mean = json.loads(run(["evaluate", str(out), "--episodes", "5", "--json"], cli_env).stdout)["mean"]
    assert mean >= 475  # CartPole-v1 is solved at 475


def test_render_writes_an_animated_gif_and_a_png_strip(tmp_path, cli_env):
    from PIL import Image

    out = tmp_path / "ll"
    res = run(["train", "--env", "LunarLanderContinuous-v3", "--set", "policy.kind=linear", "--iterations", "1",
               "--set", "env.max_episode_steps=40", "--set", "train.eval_every=0", "--out", str(out), "--quiet"],
              cli_env)
    assert res.returncode == 0, res.stderr
    gif = run(["render", str(out)], cli_env)
    assert gif.returncode == 0, gif.stderr
    assert "1 episode: return" in gif.stdout and "40 steps" in gif.stdout and "41 frames" in gif.stdout
    with Image.open(out / "episode.gif") as im:
        assert im.format == "GIF" and im.n_frames == 41 and im.info["duration"] == 20  # LunarLander: 50 fps
    png = run(["render", str(out / "policy.npz"), "--episodes", "2", "--seed", "3", "--out", str(tmp_path / "s.png")],
              cli_env)
    assert png.returncode == 0, png.stderr
    with Image.open(tmp_path / "s.png") as im:
        assert im.format == "PNG" and im.width > 8 * im.height  # eight frames side by side


def _default_sigint():
    """Ctrl-C as at a terminal, even when the suite runs in the background (a shell's ``&`` leaves
    SIGINT ignored, and Python then installs no KeyboardInterrupt handler)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_checkpoints_and_resume_finishes_like_uninterrupted(tmp_path, cli_env):
    args = ["--set", "env.max_episode_steps=100", "--set", "train.checkpoint_every=1000", "--seed", "2", "--quiet"]
    full = tmp_path / "full"  # 300 iterations (~3 s): Ctrl-C lands mid-run
    assert run(["train", "--iterations", "300", "--out", str(full)] + args, cli_env).returncode == 0
    part = tmp_path / "part"
    proc = subprocess.Popen(EXARL + ["train", "--iterations", "300", "--out", str(part)] + args, env=cli_env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_default_sigint)
    deadline = time.time() + 60
    while time.time() < deadline and len((part / "metrics.csv").read_text().splitlines()
                                         if (part / "metrics.csv").exists() else []) < 4:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "--resume" in err
    done = len((part / "metrics.csv").read_text().splitlines()) - 1
    assert 0 < done < 300
    res = run(["train", "--resume", str(part), "--quiet"], cli_env)
    assert res.returncode == 0, res.stderr
    np.testing.assert_array_equal(exarl.load_policy(part).theta, exarl.load_policy(full).theta)


@pytest.mark.parametrize("args,needle", [
    (["train", "--env", "Pendulum-v9"], "unknown environment id 'Pendulum-v9'"),
    (["train", "--set", "agent.stepsize=0.1"], "did you mean 'step_size'"),
    (["train", "--set", "agent.noise=abc"], "agent.noise = 'abc': expected float"),
    (["train", "--set", "agent.top_directions=9"], "top_directions = 9"),
    (["train", "--set", "agent.noise=0"], "agent.noise = 0.0 must be > 0"),
    (["train", "--set", "noise"], "expected key=value"),
    (["train", "no/such/config.toml"], "config file not found"),
    (["train", "--env", "tests.helpers:DictObsEnv"], "is not a flat Box"),
    (["train", "--env", "tests.helpers:NoSuchEnv"], "has no attribute 'NoSuchEnv'"),
    (["train", "--env", "nosuchmodule:Env"], "cannot import module 'nosuchmodule'"),
    (["train", "--resume", "no/such/run"], "run directory not found"),
    (["evaluate", "no/such/run"], "policy file not found"),
])
def test_bad_input_is_one_clear_line_and_exit_2(tmp_path, cli_env, args, needle):
    res = run(args + (["--iterations", "1", "--out", str(tmp_path / "r")] if args[0] == "train" and
                      "--resume" not in args else []), cli_env)
    assert res.returncode == 2, res.stderr
    assert needle in res.stderr
    assert "Traceback" not in res.stderr
    assert not (tmp_path / "r").exists()


def test_bad_config_file_names_the_file_and_key(tmp_path, cli_env):
    cfg = tmp_path / "bad.toml"
    cfg.write_text('[agent]\nnoise = 0.1\nn_direction = 4\n')
    res = run(["train", str(cfg)], cli_env)
    assert res.returncode == 2 and str(cfg) in res.stderr and "did you mean 'n_directions'" in res.stderr
    cfg.write_text('[agent\nnoise = 0.1\n')
    res = run(["train", str(cfg)], cli_env)
    assert res.returncode == 2 and "invalid TOML" in res.stderr and "line 1" in res.stderr


def test_corrupt_policy_file_is_reported(tmp_path, cli_env):
    bad = tmp_path / "policy.npz"
    bad.write_bytes(b"not a zip")
    res = run(["evaluate", str(bad)], cli_env)
    assert res.returncode == 2 and "not a readable exarl policy file" in res.stderr


def test_resume_without_checkpoint_is_reported(tmp_path, cli_env):
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "config.toml").write_text("")
    res = run(["train", "--resume", str(tmp_path / "r")], cli_env)
    assert res.returncode == 2 and "no checkpoint" in res.stderr


def test_existing_run_is_not_overwritten(tmp_path, cli_env):
    out = tmp_path / "r"
    assert run(["train", "--iterations", "1", "--out", str(out), "--set", "env.max_episode_steps=10"],
               cli_env).returncode == 0
    res = run(["train", "--iterations", "1", "--out", str(out)], cli_env)
    assert res.returncode == 2 and "--resume" in res.stderr


def test_envs_lists_exarl_and_gymnasium_envs(cli_env):
    res = run(["envs"], cli_env)
    assert res.returncode == 0 and "exarl/Latency-v0" in res.stdout and "LunarLanderContinuous-v3" in res.stdout


TINY = ["--set", "env.max_episode_steps=10", "--set", "agent.n_directions=1", "--set", "policy.kind=linear",
        "--set", "train.checkpoint_every=1", "--set", "train.eval_every=0", "--set", "train.eval_episodes=1",
        "--quiet"]


def test_resume_falls_back_to_the_newest_readable_checkpoint_and_says_so(tmp_path, cli_env):
    run_dir = tmp_path / "r"
    assert run(["train", "--iterations", "3", "--out", str(run_dir)] + TINY, cli_env).returncode == 0
    ckpts = run_dir / "checkpoints"
    os.truncate(ckpts / "ckpt_000003.npz", 100)  # truncated: zipfile.BadZipFile
    os.truncate(ckpts / "ckpt_000002.npz", 0)  # empty: EOFError
    res = run(["train", "--resume", str(run_dir), "--iterations", "4", "--quiet"], cli_env)
    assert res.returncode == 0, res.stderr
    notes = [line for line in res.stderr.splitlines() if "resuming from" in line]
    assert len(notes) == 1 and "ckpt_000001.npz" in notes[0], res.stderr
    assert "ckpt_000003.npz: truncated" in notes[0] and "ckpt_000002.npz: empty" in notes[0]
    rows = (run_dir / "metrics.csv").read_text().splitlines()[1:]
    assert [int(float(r.split(",")[0])) for r in rows] == [1, 2, 3, 4]
    for path in ckpts.glob("*.npz"):
        os.truncate(path, 10)
    res = run(["train", "--resume", str(run_dir), "--quiet"], cli_env)
    assert res.returncode == 2 and "no usable checkpoint" in res.stderr and "Traceback" not in res.stderr


@pytest.mark.parametrize("args,needle", [
    (["--env", "Pendulum-v1", "--set", "policy.kind=mlp", "--set", "agent.step_size=1e308"], "theta non-finite"),
    (["--env", "tests.helpers:FlakyEnv", "--set", "env.kwargs={bad_every=1}"], "every candidate returned NaN"),
])
def test_a_run_that_fails_on_its_first_iteration_leaves_nothing(tmp_path, cli_env, args, needle):
    """Bad input only the first update can show: exit 2, one error line, the new run directory removed."""
    res = run(["train", "--iterations", "2", "--quiet", "--set", "env.max_episode_steps=10"] + args, cli_env,
              cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    last = res.stderr.strip().splitlines()[-1]
    assert last.startswith("exarl: error: ") and needle in last and "removed" in last
    assert "Traceback" not in res.stderr
    assert list(tmp_path.iterdir()) == []

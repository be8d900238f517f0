"""Deep RL beside PARS on the IEEE 39-bus env: what a user gets from Stable-Baselines3 in the same time.

PARS trains ``configs/ieee39_quick.toml`` (seeds 0-2, one core each); its median wall time T is the
budget. SB3's PPO (with ``VecNormalize``, as SB3's docs recommend for PPO), SAC and TD3 (Gaussian action
noise 0.1, SB3's docs example) train with their default hyperparameters on the same Gymnasium id with
the quick config's env arguments (a random training case per episode, one episode at a time) for
10 x T of training wall time each, 3 seeds, one torch thread. Every policy is scored by the same
per-case code as the baselines (:func:`exarl.shedding.evaluation.run`, the 7 training cases, Eq. 1
under the paper's 4-s rule): PARS at its checkpoints, SB3 at points of its own training clock (time
spent evaluating is not counted), at T and 10 x T in the table.

    python benchmarks/ieee39_deeprl.py [--seeds 0 1 2] [--algos PPO SAC TD3] [--parallel 2]

Writes benchmarks/results/ieee39_deeprl.{md,csv,png}. Needs ``pip install -e '.[bench]'``. Each
finished run is kept in ``--out`` (PARS's run directories, SB3's scores as ``ALGO-sSEED.json``): a
rerun after a crash or kill trains only what is missing.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).parent / "results"
ENV_ID = "exarl/IEEE39LoadShedding-v0"
QUICK = Path(__file__).parent.parent / "configs" / "ieee39_quick.toml"
ALGOS = ("PPO", "SAC", "TD3")
CURVE_POINTS = (0.1, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 5.0, 7.5, 10.0)
"""Where SB3's policies are scored, in units of the PARS budget T."""


def quick_env_kwargs() -> dict:
    from exarl.config import load_config

    return dict(load_config(QUICK).env.kwargs)


def score(controller) -> dict:
    """Total reward (Eq. 1, paper rule), envelope passes and MW shed of ``controller`` on the 7 training cases."""
    from exarl.shedding import evaluation
    from exarl.shedding.scenarios import TRAIN

    results = evaluation.run(controller, TRAIN, evaluation.reported_kwargs(quick_env_kwargs()))
    return {"reward": sum(r.reward for r in results), "envelope": sum(r.meets_envelope for r in results),
            "mw": sum(sum(r.shed_mw.values()) for r in results)}


# -- PARS -----------------------------------------------------------------------------------------

def train_pars(seed: int, out: Path) -> Path:
    """``exarl train configs/ieee39_quick.toml`` with a checkpoint every 5 iterations, all kept."""
    if not (out / "policy.npz").is_file():
        subprocess.run([sys.executable, "-m", "exarl.cli", "train", str(QUICK), "--seed", str(seed), "--out", str(out),
                        "--quiet", "--set", "train.checkpoint_every=5", "--set", "train.keep_checkpoints=1000"],
                       check=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    return out


class CheckpointController:
    """A PARS checkpoint (theta and the normalizer it had then) as a controller."""

    env_overrides: dict = {}

    def __init__(self, run: Path, checkpoint: Path):
        from exarl.agents import make_agent
        from exarl.api import LoadedPolicy
        from exarl.config import load_config
        from exarl.runs import RunDir, read_checkpoint

        self.policy = LoadedPolicy(run)
        state = read_checkpoint(checkpoint).state
        config = load_config(RunDir(run).config_path)
        agent = make_agent(config.agent, len(state.theta), config.train.seed)
        self.policy.theta, self.policy.normalizer = state.theta, agent.normalizer(state)
        self.name = "PARS"

    def reset(self, scenarios, load_mw) -> None:
        self.policy.reset()

    def act(self, t: float, obs: np.ndarray) -> np.ndarray:
        return np.atleast_2d(self.policy(obs))


def pars_curve(run: Path) -> list[dict]:
    from exarl.runs import RunDir, read_checkpoint

    rows = []
    for ckpt in RunDir(run).checkpoints.paths():
        wall = read_checkpoint(ckpt).wall_time_s
        rows.append({"method": "PARS", "train_s": wall, **score(CheckpointController(run, ckpt))})
    return sorted(rows, key=lambda r: r["train_s"])


# -- Stable-Baselines3 ----------------------------------------------------------------------------

class SB3Controller:
    """An SB3 model (and its VecNormalize statistics, if any) as a deterministic controller."""

    env_overrides: dict = {}

    def __init__(self, model, vecnormalize=None):
        self.model, self.vecnormalize, self.name = model, vecnormalize, type(model).__name__

    def reset(self, scenarios, load_mw) -> None:
        pass

    def act(self, t: float, obs: np.ndarray) -> np.ndarray:
        if self.vecnormalize is not None:
            obs = self.vecnormalize.normalize_obs(obs)
        return self.model.predict(obs, deterministic=True)[0]


def train_sb3(job: tuple[str, int, float]) -> list[dict]:
    """One SB3 run of ``budget_s`` training seconds; its scores at the curve points."""
    algo, seed, unit_s = job
    import torch

    torch.set_num_threads(1)
    import gymnasium as gym
    import stable_baselines3 as sb3
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import exarl  # noqa: F401  (registers the env id)

    env = DummyVecEnv([lambda: Monitor(gym.make(ENV_ID, **quick_env_kwargs()))])
    vecnormalize = VecNormalize(env) if algo == "PPO" else None
    extra = {"action_noise": NormalActionNoise(np.zeros(3), 0.1 * np.ones(3))} if algo == "TD3" else {}
    model = getattr(sb3, algo)("MlpPolicy", vecnormalize or env, seed=seed, verbose=0, **extra)
    points = [f * unit_s for f in CURVE_POINTS]
    rows: list[dict] = []

    class Clock(BaseCallback):
        """Scores the policy at each point of the training clock (evaluation time excluded); stops at the last."""

        def _on_training_start(self) -> None:
            self.start, self.paused = time.perf_counter(), 0.0

        def _on_step(self) -> bool:
            train_s = time.perf_counter() - self.start - self.paused
            if train_s < points[len(rows)]:
                return True
            t0 = time.perf_counter()
            if vecnormalize is not None:
                vecnormalize.training = False
            rows.append({"method": algo, "seed": seed, "train_s": train_s, "env_steps": self.num_timesteps,
                         **score(SB3Controller(model, vecnormalize))})
            if vecnormalize is not None:
                vecnormalize.training = True
            self.paused += time.perf_counter() - t0
            return len(rows) < len(points)

    model.learn(total_timesteps=10**10, callback=Clock())
    return rows


# -- the report -----------------------------------------------------------------------------------

def at(rows: list[dict], seconds: float) -> dict:
    """The last scored row at or before ``seconds`` of training (the first if none is)."""
    before = [r for r in rows if r["train_s"] <= seconds * 1.02]
    return before[-1] if before else rows[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--algos", nargs="+", default=list(ALGOS), choices=ALGOS)
    ap.add_argument("--parallel", type=int, default=2, help="runs at a time (one core each)")
    ap.add_argument("--out", type=Path, default=RESULTS / "tmp-deeprl")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    with ProcessPoolExecutor(args.parallel) as pool:
        runs = list(pool.map(train_pars, args.seeds, [args.out / f"pars-s{s}" for s in args.seeds]))
    from exarl.runs import RunDir

    walls = [float(RunDir(r).metrics.rows()[-1]["wall_time_s"]) for r in runs]
    unit = float(np.median(walls))
    curves = {("PARS", s): pars_curve(r) for s, r in zip(args.seeds, runs)}
    jobs = [(a, s, unit) for a in args.algos for s in args.seeds]
    saved = {job: args.out / f"{job[0]}-s{job[1]}.json" for job in jobs}  # a finished run's rows
    todo = [job for job in jobs if not saved[job].is_file()]
    with ProcessPoolExecutor(args.parallel, max_tasks_per_child=1) as pool:
        futures = {pool.submit(train_sb3, job): job for job in todo}
        for done in as_completed(futures):  # each run kept as it ends: a crash later loses none
            saved[futures[done]].write_text(json.dumps(done.result()))
    for algo, seed, _ in jobs:
        curves[algo, seed] = json.loads(saved[algo, seed, unit].read_text())
    write(curves, unit, args)


def write(curves: dict, unit: float, args) -> None:
    from exarl.shedding import baselines as bl
    from exarl.shedding.report import baseline_controllers

    RESULTS.mkdir(exist_ok=True)
    with open(RESULTS / "ieee39_deeprl.csv", "w", newline="") as f:
        w = csv.DictWriter(f, ["method", "seed", "train_s", "env_steps", "reward", "envelope", "mw"],
                           extrasaction="ignore")
        w.writeheader()
        for (method, seed), rows in curves.items():
            w.writerows({**r, "method": method, "seed": seed} for r in rows)
    rule = score(bl.ShedWhileLow())
    base = {c.name: score(c) for c in baseline_controllers()}
    lines = [f"# Deep RL beside PARS on `{ENV_ID}` (7 training cases, Eq. 1 under the paper's 4-s rule)", "",
             f"PARS budget T = {unit / 60:.1f} min (median wall time of `configs/ieee39_quick.toml`, seeds "
             f"{', '.join(map(str, args.seeds))}); SB3 at T and 10 x T of training time, one core each.", "",
             "| method | seed | at T: reward | envelope | MW | at 10 x T: reward | envelope | MW "
             "| env steps at 10 x T |",
             "|---|---|---|---|---|---|---|---|---|"]
    for (method, seed), rows in curves.items():
        cells = [cell(rows[-1] if method == "PARS" else at(rows, unit))]
        cells.append("| |" if method == "PARS" else cell(at(rows, 10 * unit)))
        steps = "" if method == "PARS" else at(rows, 10 * unit)["env_steps"]
        lines.append(f"| {method} | {seed} | {' | '.join(cells)} | {steps} |")
    for name, g in {**base, rule_name(): rule}.items():
        lines.append(f"| {name} | | {cell(g)} | | | | |")
    (RESULTS / "ieee39_deeprl.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    plot(curves, unit, rule["reward"], base["no action"]["reward"])


def cell(row: dict) -> str:
    return f"{row['reward']:.1f} | {row['envelope']} / 7 | {row['mw']:.0f}"


def rule_name() -> str:
    from exarl.shedding.baselines import ShedWhileLow

    return ShedWhileLow().name


def plot(curves: dict, unit: float, rule: float, none: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for i, method in enumerate(dict.fromkeys(m for m, _ in curves)):
        for j, rows in enumerate(v for k, v in curves.items() if k[0] == method):
            ax.plot([r["train_s"] / 60 for r in rows], [r["reward"] for r in rows], color=f"C{i}", alpha=0.8,
                    marker="o" if method != "PARS" else None, ms=3, label=method if j == 0 else None)
    ax.axhline(rule, color="k", ls="--", lw=1, label="shed while V < 0.95")
    ax.axhline(none, color="gray", ls=":", lw=1, label="no action")
    ax.axvline(unit / 60, color="gray", lw=0.5)
    ax.set_xscale("log")
    ax.set_xlabel("training wall time (min, one core)")
    ax.set_ylabel("total reward, 7 training cases (Eq. 1)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(RESULTS / "ieee39_deeprl.png", dpi=120)


if __name__ == "__main__":
    main()

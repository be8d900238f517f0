"""Table 1 of the paper, reproduced: exarl PARS vs sb3-contrib ARS at equal env-step budgets.

Table 2 hyperparameters for both (MLP [16], N = 4, b = 1, eta = 0.018, sigma = 0.1, no decay,
observations normalized), the same number of training env steps, >= 5 seeds each; every trained
policy is evaluated on 10 episodes. Writes benchmarks/results/table1.md (mean ± std over the
seeds of each policy's 10-episode mean, the pooled mean ± std over all evaluation episodes, and
wall time) and a CSV of every run.

    python benchmarks/table1.py                      # both envs, 5 seeds, default budgets
    python benchmarks/table1.py --envs Pendulum-v1 --seeds 2 --steps 100000   # a quick look

Needs ``pip install -e '.[bench]'``.
"""

from __future__ import annotations

import argparse
import csv
import tempfile
import time
from pathlib import Path

import numpy as np

import exarl

RESULTS = Path(__file__).parent / "results"
BUDGETS = {"Pendulum-v1": 500_000, "LunarLanderContinuous-v3": 500_000}
"""Training env steps per run (the same for both implementations)."""
TABLE2 = {"n_directions": 4, "top_directions": 1, "step_size": 0.018, "noise": 0.1, "decay": 1.0}
EVAL_EPISODES = 10


def run_exarl(env_id: str, seed: int, steps: int, out: Path) -> tuple[np.ndarray, float]:
    config = {"env": {"id": env_id}, "policy": {"kind": "mlp", "hidden": [16], "activation": "relu"},
              "agent": dict(TABLE2), "train": {"iterations": 10**9, "max_env_steps": steps, "seed": seed,
                                               "eval_every": 0, "eval_episodes": 1, "checkpoint_every": 10**6}}
    start = time.perf_counter()
    run = exarl.train(config, out=out)
    wall = time.perf_counter() - start
    returns, _ = exarl.evaluate_policy(run.path, EVAL_EPISODES, seed=1000 + seed)
    return returns, wall


def run_sb3(env_id: str, seed: int, steps: int) -> tuple[np.ndarray, float]:
    import gymnasium as gym
    import torch
    from sb3_contrib import ARS
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(1)
    env = VecNormalize(make_vec_env(env_id, n_envs=1, seed=seed), norm_obs=True, norm_reward=False)
    model = ARS("MlpPolicy", env, n_delta=TABLE2["n_directions"], n_top=TABLE2["top_directions"],
                learning_rate=TABLE2["step_size"], delta_std=TABLE2["noise"],
                policy_kwargs={"net_arch": [16]}, seed=seed, verbose=0)
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - start
    env.training = False
    eval_env = gym.make(env_id)
    returns = []
    for episode in range(EVAL_EPISODES):
        obs, _ = eval_env.reset(seed=1000 + seed * EVAL_EPISODES + episode)
        done, total = False, 0.0
        while not done:
            action, _ = model.predict(env.normalize_obs(obs[None]), deterministic=True)
            obs, reward, terminated, truncated, _ = eval_env.step(action[0])
            total += reward
            done = terminated or truncated
        returns.append(total)
    return np.array(returns), wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--envs", nargs="+", default=list(BUDGETS))
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--steps", type=int, help="override the per-env step budget")
    parser.add_argument("--only", choices=["exarl", "sb3"], help="run one implementation only")
    args = parser.parse_args()
    RESULTS.mkdir(exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for env_id in args.envs:
            steps = args.steps or BUDGETS[env_id]
            for seed in range(args.seeds):
                for impl in ("exarl", "sb3"):
                    if args.only and impl != args.only:
                        continue
                    if impl == "exarl":
                        returns, wall = run_exarl(env_id, seed, steps, Path(tmp) / f"{env_id}-{seed}")
                    else:
                        returns, wall = run_sb3(env_id, seed, steps)
                    rows.append({"env": env_id, "impl": impl, "seed": seed, "steps": steps, "wall_s": wall,
                                 "eval_mean": returns.mean(), "eval_std": returns.std(),
                                 "returns": " ".join(f"{r:.2f}" for r in returns)})
                    print(f"{env_id} {impl} seed {seed}: {returns.mean():8.2f} ± {returns.std():6.2f} "
                          f"({wall:.0f} s)", flush=True)
    suffix = "" if args.envs == list(BUDGETS) and not args.only else "_partial"
    with open(RESULTS / f"table1{suffix}.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    lines = ["| implementation | env | steps | seeds | mean of seed means ± std | all episodes mean ± std "
             "| wall time / run |", "|---|---|---|---|---|---|---|"]
    for env_id in args.envs:
        for impl in ("exarl", "sb3"):
            sel = [r for r in rows if r["env"] == env_id and r["impl"] == impl]
            if not sel:
                continue
            means = np.array([r["eval_mean"] for r in sel])
            every = np.array([float(x) for r in sel for x in r["returns"].split()])
            walls = np.array([r["wall_s"] for r in sel])
            name = "exarl PARS" if impl == "exarl" else "sb3-contrib ARS"
            lines.append(f"| {name} | {env_id} | {sel[0]['steps']:,} | {len(sel)} | {means.mean():.1f} ± "
                         f"{means.std():.1f} | {every.mean():.1f} ± {every.std():.1f} | {walls.mean():.0f} s |")
    table = "\n".join(lines) + "\n"
    (RESULTS / f"table1{suffix}.md").write_text(table)
    print(table)


if __name__ == "__main__":
    main()

"""Single-process training throughput on Pendulum-v1 (MLP [16], N = 4, b = 1).

Three contenders in one run, interleaved over several rounds (the machine is shared and noisy;
ratios are taken per round, and the median is reported):

* ``bare``  — a plain loop stepping ``gym.make("Pendulum-v1")`` with the same numpy policy
  (one forward per step, no learning, no bookkeeping): the ceiling of a naive trainer;
* ``exarl`` — ``exarl.train`` (the code behind ``exarl train``), whole call timed;
* ``sb3``   — sb3-contrib ARS with identical hyperparameters, ``learn()`` timed.

Targets: exarl >= 0.8 x bare and >= 8 x sb3.   Run: ``python benchmarks/throughput.py``
(needs ``pip install -e '.[bench]'``). Writes benchmarks/results/throughput.{csv,md}.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import exarl
from exarl.policies import ActionHead, make_policy

RESULTS = Path(__file__).parent / "results"


def bare_loop(steps: int) -> float:
    env = gym.make("Pendulum-v1")
    head = ActionHead(env.action_space)
    policy = make_policy("mlp", 3, 1, [16])
    net = policy.bind(np.random.default_rng(0).normal(0, 0.1, (1, policy.n_params)))
    done_steps, episode = 0, 0
    start = time.perf_counter()
    while done_steps < steps:
        obs, _ = env.reset(seed=episode)
        net.reset()
        done = False
        while not done:
            obs, _, terminated, truncated, _ = env.step(head(net(obs[None]))[0])
            done = terminated or truncated
            done_steps += 1
        episode += 1
    return done_steps / (time.perf_counter() - start)


def exarl_train(steps: int) -> float:
    iterations = max(1, steps // (8 * 200))
    config = {"env": {"id": "Pendulum-v1"}, "policy": {"kind": "mlp", "hidden": [16]},
              "agent": {"n_directions": 4, "top_directions": 1, "step_size": 0.018, "noise": 0.1},
              "train": {"iterations": iterations, "eval_every": 0, "eval_episodes": 1,
                        "checkpoint_every": iterations}}
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        run = exarl.train(config, out=Path(tmp) / "run")
        return run.state.env_steps / (time.perf_counter() - start)


def sb3_ars(steps: int) -> float:
    import torch
    from sb3_contrib import ARS

    torch.set_num_threads(1)
    model = ARS("MlpPolicy", "Pendulum-v1", n_delta=4, n_top=1, learning_rate=0.018, delta_std=0.1,
                policy_kwargs={"net_arch": [16]}, seed=0, verbose=0)
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    return model.num_timesteps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=160_000, help="env steps per contender per round")
    parser.add_argument("--sb3-steps", type=int, default=32_000, help="env steps for sb3 per round (it is slow)")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    exarl_train(16_000), bare_loop(4_000)  # warm-up (imports, allocators)
    rows = []
    for r in range(args.rounds):
        rates = {"bare": bare_loop(args.steps), "exarl": exarl_train(args.steps), "sb3": sb3_ars(args.sb3_steps)}
        rows.append(rates)
        print(f"round {r}: " + ", ".join(f"{k} {v:,.0f} steps/s" for k, v in rates.items()), flush=True)
    vs_bare = statistics.median(r["exarl"] / r["bare"] for r in rows)
    vs_sb3 = statistics.median(r["exarl"] / r["sb3"] for r in rows)
    RESULTS.mkdir(exist_ok=True)
    with open(RESULTS / "throughput.csv", "w") as f:
        f.write("round,bare_steps_per_s,exarl_steps_per_s,sb3_steps_per_s\n")
        for i, r in enumerate(rows):
            f.write(f"{i},{r['bare']:.1f},{r['exarl']:.1f},{r['sb3']:.1f}\n")
    med = {k: statistics.median(r[k] for r in rows) for k in rows[0]}
    md = (f"| contender | env steps/s (median of {args.rounds}) |\n|---|---|\n"
          + "".join(f"| {k} | {v:,.0f} |\n" for k, v in med.items())
          + f"\nexarl / bare = **{vs_bare:.2f}** (target >= 0.8); exarl / sb3-contrib ARS = **{vs_sb3:.1f}** "
            f"(target >= 8)\n")
    (RESULTS / "throughput.md").write_text(md)
    print(md)


if __name__ == "__main__":
    main()

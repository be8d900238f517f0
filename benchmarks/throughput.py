"""Single-process training throughput on Pendulum-v1 (MLP [16], N = 4, b = 1).

Three contenders in one run, interleaved over several rounds (the machine is shared and noisy:
ratios are taken per round and the median is reported):

* ``plain`` -- what a user would write without exarl: ``gym.make("Pendulum-v1")`` stepped one
  episode at a time by a numpy MLP ``W2 @ tanh(W1 @ o + b1)``, nothing else (no learning, no
  bookkeeping), for as many episodes as exarl's run has (iterations x 2N);
* ``exarl`` -- ``exarl.train`` (the code behind ``exarl train``), the whole call timed: set-up,
  rollouts, updates, metrics, checkpoints;
* ``sb3``   -- sb3-contrib ARS with the same hyperparameters, ``learn()`` timed (1 torch thread).

Targets: exarl >= 1.0 x plain and >= 10 x sb3.   Run: ``python benchmarks/throughput.py``
(sb3 needs ``pip install -e '.[bench]'``; ``--no-sb3`` leaves it out). Writes
benchmarks/results/throughput.{csv,md}. Wall-clock steps/s are the result; process CPU seconds
are recorded beside them (less sensitive to other jobs on the machine) as a check.
``--split`` instead prints where an env step's time goes inside both loops (the profile behind
the numbers: ``perf_counter`` around each part, the exarl side a copy of ``run_episodes``' loop).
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

RESULTS = Path(__file__).parent / "results"
N_DIRECTIONS = 4


def plain_loop(episodes: int) -> tuple[int, float, float]:
    """(env steps, wall s, CPU s) of ``episodes`` Pendulum episodes driven by a numpy MLP [16]."""
    wall, cpu = time.perf_counter(), time.process_time()
    env = gym.make("Pendulum-v1")
    rng = np.random.default_rng(0)
    w1, b1, w2 = rng.normal(0, 0.1, (16, 3)), np.zeros(16), rng.normal(0, 0.1, (1, 16))
    steps = 0
    for episode in range(episodes):
        obs, _ = env.reset(seed=episode)
        done = False
        while not done:
            obs, _, terminated, truncated, _ = env.step(w2 @ np.tanh(w1 @ obs + b1))
            done = terminated or truncated
            steps += 1
    env.close()
    return steps, time.perf_counter() - wall, time.process_time() - cpu


def exarl_train(iterations: int) -> tuple[int, float, float]:
    """(env steps, wall s, CPU s) of ``exarl.train`` for ``iterations`` iterations."""
    config = {"env": {"id": "Pendulum-v1"}, "policy": {"kind": "mlp", "hidden": [16]},
              "agent": {"n_directions": N_DIRECTIONS, "top_directions": 1, "step_size": 0.018, "noise": 0.1},
              "train": {"iterations": iterations, "eval_every": 0, "eval_episodes": 1,
                        "checkpoint_every": iterations}}
    with tempfile.TemporaryDirectory() as tmp:
        wall, cpu = time.perf_counter(), time.process_time()
        run = exarl.train(config, out=Path(tmp) / "run")
        return run.state.env_steps, time.perf_counter() - wall, time.process_time() - cpu


def sb3_ars(steps: int) -> tuple[int, float, float]:
    """(env steps, wall s, CPU s) of sb3-contrib ARS ``learn()`` for about ``steps`` env steps."""
    import torch
    from sb3_contrib import ARS

    torch.set_num_threads(1)
    model = ARS("MlpPolicy", "Pendulum-v1", n_delta=N_DIRECTIONS, n_top=1, learning_rate=0.018, delta_std=0.1,
                policy_kwargs={"net_arch": [16]}, seed=0, verbose=0)
    wall, cpu = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=steps)
    return model.num_timesteps, time.perf_counter() - wall, time.process_time() - cpu


def cost_split(rounds: int = 7) -> dict[str, dict[str, float]]:
    """Microseconds per env step of each part of the plain loop and of exarl's rollout loop (8 copies,
    one batched forward per step), medians over ``rounds``: where the two loops differ."""
    from exarl.envs import EnvConfig, make_pool
    from exarl.normalizer import ObsNormalizer
    from exarl.policies import ActionHead, make_policy
    from exarl.rollout import _Trace

    clock = time.perf_counter

    def plain(episodes: int = 200) -> dict[str, float]:
        env = gym.make("Pendulum-v1")
        rng = np.random.default_rng(0)
        w1, b1, w2 = rng.normal(0, 0.1, (16, 3)), np.zeros(16), rng.normal(0, 0.1, (1, 16))
        acc, steps = {"env step": 0.0, "policy": 0.0, "reset": 0.0}, 0
        for episode in range(episodes):
            t0 = clock()
            obs, _ = env.reset(seed=episode)
            acc["reset"] += clock() - t0
            done = False
            while not done:
                t0 = clock()
                action = w2 @ np.tanh(w1 @ obs + b1)
                t1 = clock()
                obs, _, terminated, truncated, _ = env.step(action)
                acc["policy"] += t1 - t0
                acc["env step"] += clock() - t1
                done, steps = terminated or truncated, steps + 1
        return {k: v / steps * 1e6 for k, v in acc.items()}

    k = 2 * N_DIRECTIONS
    pool = make_pool(EnvConfig("Pendulum-v1"), k)
    head, policy = ActionHead(pool.action_space), make_policy("mlp", 3, 1, [16])
    normalize = ObsNormalizer(np.array([0.1, 0.2, 0.3]), np.array([1.1, 0.9, 0.5]))
    rng = np.random.default_rng(0)

    def exarl_loop(batches: int = 25) -> dict[str, float]:
        parts = ("pool step (8 envs)", "normalize + forward", "action head", "trace", "mask", "reset", "reduce")
        acc, steps = dict.fromkeys(parts, 0.0), 0
        for b in range(batches):
            net = policy.bind(rng.normal(0, 0.1, (k, policy.n_params)))
            t0 = clock()
            obs = pool.reset(list(range(k * b, k * b + k)))
            net.reset()
            trace, active, normalized = _Trace(k, 3), np.ones(k, dtype=bool), np.empty((k, 3))
            acc["reset"] += clock() - t0
            while True:
                t0 = clock()
                t = trace.next()
                trace.obs[t], trace.active[t] = obs, active
                t1 = clock()
                x = net(normalize(obs, out=normalized))
                t2 = clock()
                actions = head(x)
                t3 = clock()
                obs, reward, terminated, truncated = pool.step(actions, active)
                t4 = clock()
                trace.rewards[t] = reward
                active = np.greater(active, terminated | truncated)
                stop = not np.count_nonzero(active)
                t5 = clock()
                for part, dt in zip(parts, (t4 - t3, t2 - t1, t3 - t2, t1 - t0, t5 - t4)):
                    acc[part] += dt
                if stop:
                    break
            t0 = clock()
            steps += int(trace.result(0.0).steps.sum())
            acc["reduce"] += clock() - t0
        return {part: v / steps * 1e6 for part, v in acc.items()}

    plain(5), exarl_loop(2)
    runs = {"plain": [], "exarl": []}
    for _ in range(rounds):
        runs["plain"].append(plain())
        runs["exarl"].append(exarl_loop())
    return {name: {part: statistics.median(r[part] for r in rows) for part in rows[0]} for name, rows in runs.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--iterations", type=int, default=100,
                        help="exarl iterations per round (x 2N episodes of 200 steps; the plain loop runs as many)")
    parser.add_argument("--sb3-steps", type=int, default=32_000, help="env steps for sb3 per round (it is slow)")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--no-sb3", action="store_true", help="leave sb3-contrib out (not installed)")
    parser.add_argument("--split", action="store_true", help="print where an env step's time goes, then stop")
    args = parser.parse_args()
    if args.split:
        for name, parts in cost_split().items():
            print(f"{name}: " + ", ".join(f"{part} {us:.2f}" for part, us in parts.items())
                  + f"; total {sum(parts.values()):.2f} us per env step")
        return
    episodes = args.iterations * 2 * N_DIRECTIONS
    contenders = {"plain": lambda: plain_loop(episodes), "exarl": lambda: exarl_train(args.iterations)}
    if not args.no_sb3:
        contenders["sb3"] = lambda: sb3_ars(args.sb3_steps)
    exarl_train(5), plain_loop(10)  # warm-up (imports, allocators)
    rows = []
    for r in range(args.rounds):
        names = list(contenders)
        names = names[r % len(names):] + names[:r % len(names)]  # each contender leads a round in turn
        row = {}
        for name in names:
            steps, wall, cpu = contenders[name]()
            row[name], row[name + "_cpu"] = steps / wall, steps / cpu
        rows.append(row)
        print(f"round {r}: " + ", ".join(f"{k} {row[k]:,.0f} steps/s (CPU {row[k + '_cpu']:,.0f})"
                                         for k in contenders), flush=True)
    ratio = {(a, b): statistics.median(row[a] / row[b] for row in rows) for a, b in
             [("exarl", "plain"), ("exarl", "sb3")] if b in contenders}
    ratio_cpu = {(a, b): statistics.median(row[a + "_cpu"] / row[b + "_cpu"] for row in rows) for a, b in ratio}
    RESULTS.mkdir(exist_ok=True)
    columns = [f"{k}{s}" for k in contenders for s in ("", "_cpu")]
    with open(RESULTS / "throughput.csv", "w") as f:
        f.write("round," + ",".join(f"{c}_steps_per_s" for c in columns) + "\n")
        for i, row in enumerate(rows):
            f.write(f"{i}," + ",".join(f"{row[c]:.1f}" for c in columns) + "\n")
    labels = {"plain": "plain loop: `gym.make(\"Pendulum-v1\")`, numpy MLP `W2 @ tanh(W1 @ o + b1)`, one env",
              "exarl": "`exarl.train` (whole call: set-up, rollouts, updates, metrics, checkpoints)",
              "sb3": "sb3-contrib ARS, same hyperparameters (`learn()` only, 1 torch thread)"}
    md = (f"Pendulum-v1, MLP [16], N = {N_DIRECTIONS}, b = 1, one process; {args.iterations} iterations "
          f"({episodes} episodes) per round for exarl and the plain loop, {args.sb3_steps:,} steps for sb3; "
          f"{args.rounds} interleaved rounds, median.\n\n"
          "| contender | env steps/s (wall) | env steps/s (CPU) |\n|---|---|---|\n"
          + "".join(f"| {labels[k]} | {statistics.median(r[k] for r in rows):,.0f} | "
                    f"{statistics.median(r[k + '_cpu'] for r in rows):,.0f} |\n" for k in contenders)
          + "\n" + "; ".join(f"{a} / {b} = **{v:.2f}** (CPU {ratio_cpu[a, b]:.2f}; target >= "
                             f"{1.0 if b == 'plain' else 10.0:g})" for (a, b), v in ratio.items()) + "\n")
    (RESULTS / "throughput.md").write_text(md)
    print(md)


if __name__ == "__main__":
    main()

"""Beyond Table 1: the tuned configs over 5 seeds, each policy evaluated on 10 episodes.

Targets: mean evaluation >= -200 on Pendulum-v1 and >= 230 on LunarLanderContinuous-v3 (the
mean over the seeds of each trained policy's 10-episode mean), with the wall time it takes.
Runs go two at a time (one per core); every run is a single process, and its wall time is its own.

    python benchmarks/beyond_table1.py                        # both tuned configs, seeds 0-4
    python benchmarks/beyond_table1.py --configs configs/pendulum_tuned.toml --seeds 2

Writes benchmarks/results/beyond_table1.{md,csv}.
"""

from __future__ import annotations

import argparse
import csv
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

import exarl
from exarl.config import load_config

ROOT = Path(__file__).resolve().parent.parent
RESULTS = Path(__file__).parent / "results"
CONFIGS = {"configs/pendulum_tuned.toml": -200.0, "configs/lunarlander_tuned.toml": 230.0}
EVAL_EPISODES = 10


def one_run(config_path: str, seed: int, out: str) -> dict:
    config = load_config(ROOT / config_path, [f"train.seed={seed}"])
    start = time.perf_counter()
    run = exarl.train(config, out=out)
    wall = time.perf_counter() - start
    returns, _ = exarl.evaluate_policy(run.path, EVAL_EPISODES, seed=1000 + seed)
    return {"config": config_path, "env": config.env.id, "seed": seed, "env_steps": run.state.env_steps,
            "wall_s": wall, "eval_mean": float(returns.mean()), "eval_std": float(returns.std()),
            "returns": " ".join(f"{r:.2f}" for r in returns)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--configs", nargs="+", default=list(CONFIGS))
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp, ProcessPoolExecutor(args.workers) as pool:
        jobs = [pool.submit(one_run, c, s, str(Path(tmp) / f"{Path(c).stem}-{s}"))
                for c in args.configs for s in range(args.seeds)]
        for job in jobs:
            row = job.result()
            rows.append(row)
            print(f"{row['config']} seed {row['seed']}: {row['eval_mean']:8.2f} ± {row['eval_std']:6.2f} "
                  f"({row['env_steps']:,} steps, {row['wall_s']:.0f} s)", flush=True)
    RESULTS.mkdir(exist_ok=True)
    suffix = "" if args.configs == list(CONFIGS) and args.seeds >= 5 else "_partial"
    with open(RESULTS / f"beyond_table1{suffix}.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    lines = ["| config | env | steps / run | seeds | per-seed means | mean of seed means ± std | target "
             "| wall time / run |", "|---|---|---|---|---|---|---|---|"]
    for config in args.configs:
        sel = [r for r in rows if r["config"] == config]
        means = np.array([r["eval_mean"] for r in sel])
        walls = np.array([r["wall_s"] for r in sel])
        target = CONFIGS.get(config)
        verdict = "" if target is None else f"≥ {target:g}: {'met' if means.mean() >= target else 'not met'}"
        lines.append(f"| `{config}` | {sel[0]['env']} | {sel[0]['env_steps']:,} | {len(sel)} | "
                     f"{', '.join(f'{m:.0f}' for m in means)} | {means.mean():.1f} ± {means.std():.1f} | {verdict} | "
                     f"{walls.mean():.0f} s (max {walls.max():.0f} s) |")
    table = "\n".join(lines) + "\n"
    (RESULTS / f"beyond_table1{suffix}.md").write_text(table)
    print(table)


if __name__ == "__main__":
    main()

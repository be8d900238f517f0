"""Speed-up vs ranks on the IEEE 39-bus env (paper Figure 4): measured at 1-2 actors, projected
beyond from a latency env calibrated to this env's measured episode cost.

Measured: ``configs/ieee39_quick.toml`` (N = 8: 16 candidates x 7 cases = 112 episodes per
iteration), eval off, ``--rounds`` back-to-back rounds of sync on 1 and 2 ranks and async on
2 (a learner + 1 actor) and 3 ranks (2 actors); the speed-up of a round is the ratio of wall
time per iteration after the first. This machine has 2 cores, so 2 actors is as far as a
CPU-bound env can be measured.

Projected: with P ranks a sync rank simulates 112 / P episodes in one batch, and a batch's cost
per episode grows as it shrinks. The script times the grid env's rollouts at those batch sizes
in one process, then runs ``exarl/Latency-v0`` under sync at P = 1 .. 16 with a per-step sleep
set so that each rank's share costs what the grid env's measured batch of that size costs (the
framework's messages and waits are real; the simulation is a sleep, so 16 ranks fit on 2
cores). The figure labels these points "projected".

    python benchmarks/ieee39_scaling.py [--rounds 3]

Writes benchmarks/results/ieee39_scaling.{csv,md,png} (the PNG via ``exarl plot --scaling``).
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from exarl.config import load_config
from exarl.envs import make_pool

RESULTS = Path(__file__).parent / "results"
CONFIG = Path("configs/ieee39_quick.toml")
EPISODES = 16 * 7
COMMON = ["--set", "train.eval_every=0", "--set", "train.checkpoint_every=1000"]


def wall_per_iteration(args: list[str], procs: int, out: Path) -> float:
    """Mean wall seconds per iteration after the first of one ``exarl train -n procs`` run."""
    cmd = [sys.executable, "-m", "exarl.cli", "train", *args, *COMMON, "--out", str(out), "--quiet", "-n", str(procs)]
    res = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stderr[-2000:]}")
    with open(out / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return (float(rows[-1]["wall_time_s"]) - float(rows[0]["wall_time_s"])) / (len(rows) - 1)


def grid_batch_cost(sizes: list[int], repeats: int = 2) -> dict[int, tuple[float, float]]:
    """Per batch size K: (seconds of a K-episode rollout with no shedding, mean steps per episode)."""
    config = load_config(CONFIG)
    out = {}
    for k in sizes:
        pool = make_pool(config.env, k)
        best, steps = np.inf, 0.0
        for _ in range(repeats):
            t0 = time.perf_counter()
            pool.reset(list(range(k)))
            active, n = np.ones(k, bool), np.zeros(k)
            while active.any():
                _, _, terminated, truncated = pool.step(np.zeros((k, 3)), active)
                n += active
                active &= ~(terminated | truncated)
            best, steps = min(best, time.perf_counter() - t0), float(n.mean())
        out[k] = (best, steps)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--iterations", type=int, default=6)
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2, 4, 8, 16])
    args = ap.parse_args()
    grid = ["--iterations", str(args.iterations), str(CONFIG)]
    rows, md = [], []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        ratios = {"sync": [], "async": []}
        for r in range(args.rounds):
            one = wall_per_iteration(grid, 1, tmp / f"s1-{r}")
            two = wall_per_iteration(grid, 2, tmp / f"s2-{r}")
            a1 = wall_per_iteration([*grid, "--workflow", "async"], 2, tmp / f"a2-{r}")
            a2 = wall_per_iteration([*grid, "--workflow", "async"], 3, tmp / f"a3-{r}")
            ratios["sync"].append(one / two)
            ratios["async"].append(a1 / a2)
            md.append(f"| {r} | {one:.2f} | {two:.2f} | {one / two:.2f} | {a1:.2f} | {a2:.2f} | {a1 / a2:.2f} |")
            print(md[-1], flush=True)
        for workflow, values in ratios.items():
            name = "sync" if workflow == "sync" else "async (x = actors; plus a learner rank)"
            rows += [(name, 1, 1.0, "measured"), (name, 2, statistics.median(values), "measured")]

        cost = grid_batch_cost([EPISODES // p for p in args.ranks])
        length = cost[EPISODES][1]
        base = None
        proj = []
        for p in args.ranks:
            k = EPISODES // p
            step_ms = 1000.0 * cost[k][0] / (k * length)
            latency = ["--env", "exarl/Latency-v0", "--set",
                       f"env.kwargs={{step_ms={step_ms:.5f},min_length={round(length)},obs_dim=7,act_dim=3}}",
                       "--set", "policy.kind=\"linear\"", "--set", "agent.n_directions=8",
                       "--set", "agent.top_directions=4", "--set", "agent.episodes_per_candidate=7",
                       "--iterations", str(args.iterations)]
            wall = wall_per_iteration(latency, p, tmp / f"lat{p}")
            base = base or wall
            rows.append(("sync", p, base / wall, "projected"))
            proj.append(f"| {p} | {k} | {1000 * cost[k][0] / k:.1f} | {step_ms:.4f} | {wall:.3f} | {base / wall:.2f} |")
            print(proj[-1], flush=True)

    RESULTS.mkdir(exist_ok=True)
    table = RESULTS / "ieee39_scaling.csv"
    with open(table, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["workflow", "ranks", "speedup", "kind"])
        w.writerows(rows)
    text = "\n".join([
        "# Speed-up on the IEEE 39-bus env", "",
        f"## Measured (`{CONFIG}`, {args.iterations} iterations per run, wall s per iteration after the first)", "",
        "| round | sync 1 rank | sync 2 ranks | speed-up | async 1 actor | async 2 actors | speed-up |",
        "|---|---|---|---|---|---|---|", *md, "",
        f"Median speed-up at 2 actors: sync **{statistics.median(ratios['sync']):.2f}**, "
        f"async **{statistics.median(ratios['async']):.2f}**.", "",
        "## Projected (exarl/Latency-v0 calibrated to the grid env's batch cost at each rank's share)", "",
        "| ranks | episodes per rank | grid ms per episode at that batch | latency step ms | wall s per iteration | "
        "speed-up |", "|---|---|---|---|---|---|", *proj, ""])
    (RESULTS / "ieee39_scaling.md").write_text(text)
    print(text)
    subprocess.run([sys.executable, "-m", "exarl.cli", "plot", "--scaling", str(table), "--out",
                    str(RESULTS / "ieee39_scaling.png")], check=True)


if __name__ == "__main__":
    main()

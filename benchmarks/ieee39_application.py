"""The IEEE 39-bus application end to end: train a config on 3 seeds, evaluate every policy on
the training cases and on faults never trained on, next to the baselines.

For each seed: ``exarl train CONFIG --seed S`` (two at a time on a 2-core machine), then the
per-case tables of ``exarl evaluate RUN --cases train|unseen`` under the paper's Eq. 1 (−M four
seconds after clearing; a policy that meets the envelope gets the same reward under the 1.5-s
training rule). The baselines (no action, two UVLS relays, shed-while-low, the best open-loop
schedule per case and the best one meeting the envelope) do not depend on the seed and are
computed once. The simulator's share of training time comes from the runs' timing.csv
(``env_s`` over the iteration wall time).

Targets (issue 9): on the training cases every seed's policy meets the envelope on every case
and has a total reward above no action, the relays and the shed-while-low rule, in <= 30 min;
on the unseen cases reward >= no action and the envelope met on >= 90 % of them; the simulator
>= 80 % of iteration wall time.

    python benchmarks/ieee39_application.py [--config configs/ieee39_quick.toml] [--seeds 0 1 2]

Writes benchmarks/results/ieee39_application.md, ieee39_{train,unseen}.{csv,md} (seed 0 with
the baselines) and ieee39_fig3b.png.
"""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from exarl.api import LoadedPolicy
from exarl.shedding import baselines as bl
from exarl.shedding import evaluation
from exarl.shedding.report import baseline_controllers, plot_recovery
from exarl.shedding.scenarios import TRAIN, UNSEEN

RESULTS = Path(__file__).parent / "results"
PAPER_RULE = {"hard_limit_s": 4.0}
"""Reported rewards use the paper's Eq. 1 (-M 4 s after clearing)."""


def train(config: Path, seed: int, out: Path) -> float:
    """One training run; its wall time (s)."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "exarl.cli", "train", str(config), "--seed", str(seed), "--out", str(out),
                    "--quiet"], check=True, env=env)
    return time.perf_counter() - t0


def simulator_share(run: Path) -> tuple[float, float]:
    """(env seconds / iteration wall seconds, mean iteration wall seconds) over a run's iterations."""
    with open(run / "timing.csv", newline="") as f:
        env_s = sum(float(r["env_s"]) for r in csv.DictReader(f))
    with open(run / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    wall = float(rows[-1]["wall_time_s"])
    return env_s / wall, wall / len(rows)


def evaluate(run: Path, scenarios, kwargs: dict) -> list[evaluation.CaseResult]:
    policy = LoadedPolicy(run)
    return evaluation.run(bl.PolicyController(policy), scenarios, kwargs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=Path("configs/ieee39_quick.toml"))
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--parallel", type=int, default=2, help="training runs at a time (one core each)")
    ap.add_argument("--out", type=Path, default=RESULTS / "tmp-ieee39")
    args = ap.parse_args()
    RESULTS.mkdir(exist_ok=True)
    runs = {s: args.out / f"{args.config.stem}-s{s}" for s in args.seeds}
    with ThreadPoolExecutor(args.parallel) as pool:
        walls = dict(zip(runs, pool.map(lambda s: train(args.config, s, runs[s]), runs)))
    kwargs = {**evaluation.env_kwargs(LoadedPolicy(runs[args.seeds[0]]).meta["env"]["kwargs"]), **PAPER_RULE}

    sets = {"train": TRAIN, "unseen": UNSEEN}
    base = {name: [r for c in baseline_controllers() for r in evaluation.run(c, cases, kwargs)]
            + evaluation.best_open_loop(cases, kwargs) for name, cases in sets.items()}
    policy = {(name, s): evaluate(run, cases, kwargs) for name, cases in sets.items() for s, run in runs.items()}

    lines = [f"# IEEE 39-bus load shedding: `{args.config}`, seeds {', '.join(map(str, args.seeds))}", "",
             "Rewards are Eq. 1 with the paper's 4-s rule, summed over the cases.", ""]
    lines += training_table(args.seeds, runs, walls, policy, base["train"])
    lines += unseen_table(args.seeds, policy, base["unseen"])
    first = args.seeds[0]
    for name in sets:
        evaluation.write(policy[(name, first)] + base[name], RESULTS, f"ieee39_{name}",
                         f"{args.config.stem} seed {first} and the baselines on '{name}'")
    plot_recovery(str(runs[first]), "15:0.1", str(RESULTS / "ieee39_fig3b.png"))
    text = "\n".join(lines) + "\n"
    (RESULTS / "ieee39_application.md").write_text(text)
    print(text)


def training_table(seeds, runs, walls, policy, base) -> list[str]:
    summary = evaluation.summary(base)
    best_baseline = max(v["total_reward"] for k, v in summary.items() if not k.startswith("best open loop"))
    lines = ["## Training cases (7: buses 4, 15, 21 x 0.05 / 0.08 s, no fault)", "",
             "| | total reward | envelope met | MW shed | ratio to best open loop / to best open loop meeting "
             "the envelope | wall time | simulator share of iteration time | s per iteration | target |",
             "|---|---|---|---|---|---|---|---|---|"]
    ol, ol_env = (summary[k]["total_reward"] for k in ("best open loop", "best open loop meeting the envelope"))
    for s in seeds:
        g = evaluation.summary(policy[("train", s)])["policy"]
        share, per_it = simulator_share(runs[s])
        met = g["passed"] == g["cases"] and g["total_reward"] > best_baseline
        lines.append(f"| seed {s} | {g['total_reward']:.1f} | {g['passed']} / {g['cases']} | {g['shed_mw']:.0f} | "
                     f"{g['total_reward'] / ol:.2f} / {g['total_reward'] / ol_env:.2f} | {walls[s] / 60:.1f} min | "
                     f"{share:.0%} | {per_it:.2f} | {'met' if met else 'NOT met'} |")
    for name, g in summary.items():
        lines.append(f"| {name} | {g['total_reward']:.1f} | {g['passed']} / {g['cases']} | {g['shed_mw']:.0f} | | | | | |")
    return lines + [""]


def unseen_table(seeds, policy, base) -> list[str]:
    none = {r.case: r.reward for r in base if r.controller == "no action"}
    lines = [f"## Faults never trained on ({len(none)}: see exarl.shedding.scenarios.UNSEEN)", "",
             "| | reward >= no action | envelope met | total reward |", "|---|---|---|---|"]
    for s in seeds:
        rs = policy[("unseen", s)]
        ok = sum(r.reward >= none[r.case] - 1e-9 for r in rs)
        met = sum(r.meets_envelope for r in rs)
        lines.append(f"| seed {s} | {ok} / {len(rs)} ({ok / len(rs):.0%}) | {met} / {len(rs)} ({met / len(rs):.0%}) | "
                     f"{sum(r.reward for r in rs):.1f} |")
    for name, g in evaluation.summary(base).items():
        rs = [r for r in base if r.controller == name]
        ok = sum(r.reward >= none[r.case] - 1e-9 for r in rs)
        lines.append(f"| {name} | {ok} / {len(rs)} | {g['passed']} / {g['cases']} | {g['total_reward']:.1f} |")
    return lines + [""]


if __name__ == "__main__":
    main()

"""Speed-up of the sync, async and rma workflows vs the number of actors (paper Figure 4).

Every point is one ``exarl train -n P`` run (P = actors for sync, actors + 1 learner for async
and rma); its throughput is env steps per second over the iterations after the first (warm-up),
taken from the run's metrics.csv (rollout + update time; evaluation excluded). Speed-ups are
ratios against the 1-actor run of the same sweep (sync with 1 rank is the serial algorithm).

Workloads:

* ``fixed``    exarl/Latency-v0, 1 ms sleep per step, 200 steps every episode;
* ``variable`` the same with lengths 20..200 drawn per episode (10x spread): stragglers;
* ``lunar``    LunarLanderContinuous-v3 (CPU-bound), P = 1, 2 actors only. The cores of a shared
  machine are taken away at times (steal time), so 1 and 2 actors run back to back for
  ``--rounds`` rounds; each round's ratio is one measurement and the target uses their median;
* ``overhead`` step_ms = 0 and one-step episodes at 16 ranks (and sync at 1 and 2, a core per
  rank), N = 32: the framework's own cost per iteration (wall time, mean after the first).

Targets: sync >= 0.9 P up to 16 actors on ``fixed``; async on ``variable`` >= 1.3 x sync
throughput at 16 actors; rma within 10 % of async; overhead <= 5 ms / iteration at 16 ranks;
lunar at 2 actors >= 1.7 x 1 actor.

Run ``python benchmarks/scaling.py`` (about 20 minutes on 2 cores; ``--quick`` for a smoke run).
Writes benchmarks/results/scaling.{csv,md,png}.
"""

from __future__ import annotations

import argparse
import csv
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from exarl.workflows import blocks

RESULTS = Path(__file__).parent / "results"
ROOT = Path(__file__).resolve().parent.parent


def latency(lengths: tuple[int, int], step_ms: float = 1.0) -> list[str]:
    lo, hi = lengths
    return ["--env", "exarl/Latency-v0", "--set", f"env.kwargs={{step_ms={step_ms},min_length={lo},max_length={hi}}}"]


ALL_WORKLOADS = ("fixed", "variable", "lunar", "overhead")
VARIABLE_LENGTHS = (20, 200)
WORKLOADS = {
    "fixed": latency((200, 200)),
    "variable": latency(VARIABLE_LENGTHS),
    "lunar": ["--env", "LunarLanderContinuous-v3"],
}


def run(args: list[str], procs: int, out: Path) -> tuple[list[dict], list[dict]]:
    """One training run; its metrics and timing rows."""
    cmd = [sys.executable, "-m", "exarl.cli", "train", *args, "--out", str(out), "--quiet", "-n", str(procs)]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    res = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stderr[-2000:]}")
    return [_numbers(out / name) for name in ("metrics.csv", "timing.csv")]


def _numbers(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return [{k: _float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def _float(text: str):
    try:
        return float(text)
    except ValueError:
        return text or None


def rollout_per_iteration(timing: list[dict]) -> float:
    """Seconds of rollout per iteration summed over ranks, after the first iteration."""
    later = [r for r in timing if r["iteration"] > 1]
    return sum(r["rollout_s"] for r in later) / max(1, len({r["iteration"] for r in later}))


def cpu_ticks() -> tuple[int, int]:
    """(steal, total) jiffies of this machine so far: the share of time the hypervisor took away."""
    try:
        with open("/proc/stat") as f:
            fields = [int(x) for x in f.readline().split()[1:9]]
    except OSError:
        return 0, 0
    return fields[7], sum(fields)


def throughput(rows: list[dict]) -> tuple[float, float]:
    """(env steps / s of rollout + update time, wall seconds / iteration with the learner's
    bookkeeping) over the iterations after the first."""
    timed = rows[1:]
    steps = rows[-1]["env_steps"] - rows[0]["env_steps"]
    seconds = sum(r["rollout_s"] + r["update_s"] for r in timed)
    return steps / seconds, (rows[-1]["wall_time_s"] - rows[0]["wall_time_s"]) / len(timed)


def common(n_directions: int, iterations: int, seed: int = 0) -> list[str]:
    return ["--set", "policy.kind=linear", "--set", f"agent.n_directions={n_directions}",
            "--set", f"agent.top_directions={max(1, n_directions // 2)}", "--set", "train.eval_every=0",
            "--set", "train.eval_episodes=1", "--set", f"train.checkpoint_every={iterations}",
            "--iterations", str(iterations), "--seed", str(seed)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--actors", type=int, nargs="+", default=[1, 2, 4, 8, 16])
    parser.add_argument("--directions", type=int, default=16, help="N for the latency sweeps (2N candidates)")
    parser.add_argument("--iterations", type=int, default=4, help="per run of the fixed-length sweep")
    parser.add_argument("--variable-iterations", type=int, default=10,
                        help="per run of the variable-length sweep (random lengths: more iterations, less noise)")
    parser.add_argument("--target-iterations", type=int, default=40,
                        help="per variable-length run at the most actors (the async / sync target)")
    parser.add_argument("--staleness", type=int, default=1, help="max_staleness of the extra async/rma runs")
    parser.add_argument("--rounds", type=int, default=5, help="back-to-back 1- and 2-actor lunar runs")
    parser.add_argument("--workloads", nargs="+", default=list(ALL_WORKLOADS), choices=ALL_WORKLOADS,
                        help="measure only these; the others keep their rows from the last scaling.csv")
    parser.add_argument("--quick", action="store_true", help="actors 1 2 4, 3 iterations, N = 8")
    args = parser.parse_args()
    if args.quick:
        args.actors, args.iterations, args.variable_iterations, args.directions = [1, 2, 4], 3, 3, 8
        args.target_iterations = 3

    # (workload, workflow label, workflow, staleness)
    stale = args.staleness
    flavours = [("sync", "sync", 0), ("async", "async", 0), ("rma", "rma", 0),
                (f"async s={stale}", "async", stale), (f"rma s={stale}", "rma", stale)]
    records = []
    with tempfile.TemporaryDirectory() as tmp:
        def measure(workload, label, workflow, s, actors, extra, n_dirs, iterations):
            procs = actors if workflow == "sync" else actors + 1
            flags = [*extra, *common(n_dirs, iterations), "--workflow", workflow]
            if s:
                flags += ["--set", f"train.max_staleness={s}"]
            out = Path(tempfile.mkdtemp(prefix=f"{workload}-{re.sub(r'[^a-z0-9]', '', label)}-{actors}-", dir=tmp))
            out.rmdir()  # a fresh path for the run directory
            steal0, total0 = cpu_ticks()
            metrics, timing = run(flags, procs, out)
            rate, per_iter = throughput(metrics)
            steal1, total1 = cpu_ticks()
            steal = (steal1 - steal0) / max(total1 - total0, 1)
            print(f"{workload:9s} {label:9s} actors {actors:2d} ranks {procs:2d}: {rate:9.0f} steps/s, "
                  f"{1000 * per_iter:8.1f} ms/iteration, steal {100 * steal:.0f} %", flush=True)
            return {"workload": workload, "workflow": label, "actors": actors, "ranks": procs,
                    "steps_per_s": rate, "s_per_iteration": per_iter, "round": 0, "steal": steal,
                    "rollout_s": rollout_per_iteration(timing), "directions": n_dirs}

        def point(*spec):
            records.append(measure(*spec))

        for workload in ("fixed", "variable"):
            if workload not in args.workloads:
                continue
            for label, workflow, s in flavours:
                if workload == "fixed" and s:
                    continue
                for actors in args.actors:
                    iterations = args.iterations if workload == "fixed" else \
                        args.target_iterations if actors == max(args.actors) else args.variable_iterations
                    point(workload, label, workflow, s, actors, WORKLOADS[workload], args.directions, iterations)
        if "lunar" in args.workloads:  # CPU-bound runs on shared cores: 1 and 2 actors back to back, repeated
            for label, workflow, s in flavours[:3]:
                for i in range(args.rounds):
                    for actors in (1, 2):
                        rec = measure("lunar", label, workflow, s, actors, WORKLOADS["lunar"], 16,
                                      20 if not args.quick else 3)
                        records.append({**rec, "round": i})
        if "overhead" in args.workloads:
            zero_cost = latency((1, 1), step_ms=0.0)
            iterations = 40 if not args.quick else 10
            for ranks in (1, 2):  # the serial algorithm, and a core per rank
                point("overhead", "sync", "sync", 0, ranks, zero_cost, 32, iterations)
            # a core per rank with the per-rank share of 16 ranks (4 candidates): what 16 cores would see per rank
            point("overhead", "sync, 4 per rank", "sync", 0, 2, zero_cost, 4, iterations)
            for label, workflow, s in flavours[:3]:
                point("overhead", label, workflow, s, 16 if workflow == "sync" else 15, zero_cost, 32, iterations)
    if set(args.workloads) != set(ALL_WORKLOADS) and (RESULTS / "scaling.csv").exists():
        with open(RESULTS / "scaling.csv", newline="") as f:  # keep the other workloads' last results
            kept = [{k: _parse(k, v) for k, v in row.items()} for row in csv.DictReader(f)
                    if row["workload"] not in args.workloads]
        records = [{"round": 0, "steal": None, "rollout_s": None, "directions": None, **r} for r in kept] + records

    for rec in records:
        same = [r for r in records if r["workload"] == rec["workload"] and r["workflow"] == rec["workflow"]
                and r["round"] == rec["round"]]
        base = min(same, key=lambda r: r["actors"])
        rec["speedup"] = rec["steps_per_s"] / base["steps_per_s"]
    RESULTS.mkdir(exist_ok=True)
    with open(RESULTS / "scaling.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, list(records[0]))
        writer.writeheader()
        writer.writerows(records)
    report(records, max(args.actors), args.staleness, args.directions)
    plot(records)


def _parse(key: str, value: str):
    """A scaling.csv field back to its type."""
    if key in ("workload", "workflow"):
        return value
    if value == "":
        return None
    return int(value) if key in ("actors", "ranks", "round", "directions") else float(value)


def _get(records, workload, workflow, actors):
    key = (workload, workflow, actors)
    return next((r for r in records if (r["workload"], r["workflow"], r["actors"]) == key), None)


def ideal_ratio(n_directions: int, actors: int, trials: int = 4000) -> float:
    """Expected sync / async iteration time on ``variable`` with free messages: sync runs
    contiguous blocks (a +/- pair shares its env seed, hence its length), async hands one
    candidate at a time to the first idle actor. What a perfect scheduler without staleness gets."""
    lo, hi = VARIABLE_LENGTHS
    rng = np.random.default_rng(0)
    sync = greedy = 0.0
    for _ in range(trials):
        lengths = np.repeat(rng.integers(lo, hi + 1, size=n_directions), 2)
        sync += max(lengths[block].sum() for block in blocks(len(lengths), actors))
        free = np.zeros(actors)
        for length in lengths:
            free[free.argmin()] += length
        greedy += free.max()
    return sync / greedy


def report(records: list[dict], top: int, s: int, n_directions: int) -> None:
    lines = ["# Workflow scaling", "", "steal: share of CPU time the hypervisor took from this VM during the run.", "",
             "| workload | workflow | round | actors | ranks | steps/s | ms/iteration | speed-up | steal |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in records:
        steal = "" if r.get("steal") in (None, "") else f"{100 * float(r['steal']):.0f} %"
        speedup = "" if r["workload"] == "overhead" else f"{r['speedup']:.2f}"  # one point per workflow
        lines.append(f"| {r['workload']} | {r['workflow']} | {r['round']} | {r['actors']} | {r['ranks']} | "
                     f"{r['steps_per_s']:.0f} | {1000 * r['s_per_iteration']:.1f} | {speedup} | {steal} |")
    lines += ["", "## Targets", ""]
    for actors in sorted({r["actors"] for r in records if r["workload"] == "fixed"}):
        r = _get(records, "fixed", "sync", actors)
        lines.append(f"- sync fixed, {actors} actors: speed-up {r['speedup']:.2f} = {r['speedup'] / actors:.2f} x P "
                     f"(target >= 0.9 x P)")
    sync_v = _get(records, "variable", "sync", top)
    for label in ("async", f"async s={s}", "rma", f"rma s={s}"):
        r = _get(records, "variable", label, top)
        if r and sync_v:
            lines.append(f"- variable, {top} actors: {label} / sync throughput = "
                         f"{r['steps_per_s'] / sync_v['steps_per_s']:.2f} (target for async >= 1.3)")
    if sync_v:
        lines.append(f"- variable, {top} actors: a perfect one-candidate-at-a-time scheduler without staleness "
                     f"would get {ideal_ratio(n_directions, top):.2f} x sync on average (N = {n_directions}, "
                     f"free messages; simulated)")
    for a, b in (("rma", "async"), (f"rma s={s}", f"async s={s}")):
        ra, rb = _get(records, "variable", a, top), _get(records, "variable", b, top)
        if ra and rb:
            lines.append(f"- variable, {top} actors: {a} / {b} = {ra['steps_per_s'] / rb['steps_per_s']:.2f} "
                         f"(target >= 0.9)")
    cores = os.cpu_count() or 1
    for r in records:
        if r["workload"] == "overhead":
            busy = min(cores, r["actors"])
            split = "" if r.get("rollout_s") is None else (
                f"; the ranks' rollouts (candidate set-up, env, policy) add up to {1000 * r['rollout_s']:.2f} ms, "
                f"{1000 * r['rollout_s'] / busy:.2f} ms spread over {busy} cores")
            lines.append(f"- overhead, {r['workflow']} at {r['ranks']} ranks, N = {r['directions'] or 32}, "
                         "zero-cost env: "
                         f"{1000 * r['s_per_iteration']:.2f} ms/iteration (target <= 5 at 16 ranks){split}")
    for label in dict.fromkeys(r["workflow"] for r in records if r["workload"] == "lunar"):
        ratios = [r["speedup"] for r in records if (r["workload"], r["workflow"], r["actors"]) == ("lunar", label, 2)]
        lines.append(f"- LunarLanderContinuous-v3, {label}: 2 actors = {statistics.median(ratios):.2f} x 1 actor, "
                     f"median of {len(ratios)} back-to-back rounds ({', '.join(f'{x:.2f}' for x in ratios)}) "
                     f"(target >= 1.7)")
    (RESULTS / "scaling.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def plot(records: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, workload in zip(axes, ("fixed", "variable")):
        rows = [r for r in records if r["workload"] == workload]
        top = max(r["actors"] for r in rows)
        ax.plot([1, top], [1, top], "k:", label="ideal")
        for label in dict.fromkeys(r["workflow"] for r in rows):
            pts = sorted((r["actors"], r["steps_per_s"]) for r in rows if r["workflow"] == label)
            base = next(r["steps_per_s"] for r in records if r["workload"] == workload and r["workflow"] == "sync"
                        and r["actors"] == 1)
            ax.plot([a for a, _ in pts], [t / base for _, t in pts], "o-", label=label)
        ax.set_xscale("log", base=2)
        ax.set_yscale("log", base=2)
        ax.set_xlabel("actors (cores)")
        ax.set_title({"fixed": "1 ms/step, 200 steps", "variable": "1 ms/step, 20..200 steps"}[workload])
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("speed-up vs 1 actor sync")
    axes[1].legend()
    fig.tight_layout()
    fig.savefig(RESULTS / "scaling.png", dpi=120)


if __name__ == "__main__":
    main()

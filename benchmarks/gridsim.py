"""Throughput of the batched grid simulator: 8 s FIDVR episodes per second vs batch size.

Each batch mixes the training faults (buses 4, 15, 21; 0, 0.05, 0.08 s). One warm-up
second is simulated first, then a full 8 s episode (1600 steps at dt = 5 ms) is timed.

    python benchmarks/gridsim.py [--batches 1 8 64 256] [--case ieee39_gridpack] [--csv out.csv]
"""

from __future__ import annotations

import argparse
import csv
import time

import numpy as np

from exarl.grid.case import load_case
from exarl.grid.scenario import sample_scenarios
from exarl.grid.simulator import Simulator


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batches", type=int, nargs="+", default=[1, 8, 64, 256])
    ap.add_argument("--case", default="ieee39_gridpack")
    ap.add_argument("--t-end", type=float, default=8.0)
    ap.add_argument("--dt", type=float, default=0.005)
    ap.add_argument("--csv", default="gridsim_bench.csv")
    a = ap.parse_args()
    case = load_case(a.case)
    rng = np.random.default_rng(0)
    rows = []
    print(f"{'batch':>6} {'episode s':>10} {'ms/episode':>11} {'episodes/s':>11} {'scen-steps/s':>13}")
    for b in a.batches:
        sim = Simulator(case, batch=b, dt=a.dt)
        sim.reset(sample_scenarios(rng, b))
        sim.advance(1.0)                                   # warm-up
        sim.reset(sample_scenarios(rng, b))
        t0 = time.perf_counter()
        c0 = time.process_time()
        sim.advance(a.t_end)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        steps = round(a.t_end / a.dt)
        row = dict(batch=b, wall_s=wall, cpu_s=cpu, ms_per_episode=1e3 * wall / b,
                   episodes_per_s=b / wall, scenario_steps_per_s=b * steps / wall)
        rows.append(row)
        print(f"{b:6d} {wall:10.2f} {row['ms_per_episode']:11.1f} {row['episodes_per_s']:11.1f} {row['scenario_steps_per_s']:13.0f}")
    with open(a.csv, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {a.csv}")


if __name__ == "__main__":
    main()

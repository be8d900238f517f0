"""GridPACK reference runs of the 39-bus FIDVR case (``../shared/reference/gridpack-runs``).

Row convention of those files: row ``t = (k+1)·dt`` is the corrector-stage network solution
of step k; a switching instant shows the left limit — the same as ``Simulator.trace()``.

Reproducing GridPACK's machine response needs one setting of theirs: the GridPACK build that
produced the runs evidently raised a machine's MBASE when its power-flow |S| exceeded it
(generators 30 and 31 here). The factor 1.2·|S| was found by fitting the faulted response
(rotor speeds then match to 8e-4 pu, 1.5e-3 without); it is a fit, not a rule found in
GridPACK's source, and it is applied for this comparison only — exarl's simulator keeps the
raw MBASE.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import gzip
from pathlib import Path

import numpy as np

from exarl.grid.case import Case, load_case
from exarl.grid.powerflow import solve_power_flow
from exarl.grid.scenario import Scenario
from exarl.grid.simulator import Simulator

DEFAULT_DIR = Path(__file__).resolve().parents[4].parent / "shared" / "reference" / "gridpack-runs"
"""Where the runs sit next to a source checkout (repo/../shared/reference/gridpack-runs)."""


def read_run(path: Path) -> tuple[list[str], np.ndarray]:
    """Header and data (n_rows, n_cols) of one gzipped CSV run."""
    with gzip.open(path, "rt") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], float)


def gridpack_case(motors: bool = True) -> Case:
    """The canonical case as GridPACK ran it (MBASE raised to 1.2·|S| where exceeded)."""
    case = load_case("ieee39_gridpack")
    if not motors:
        case = dataclasses.replace(case, dynamics=[r for r in case.dynamics if r.model != "ACMTBLU1"])
    s = np.abs(solve_power_flow(case).s_gen) * case.base_mva
    case = copy.deepcopy(case)
    over = s > case.generators.mbase
    case.generators.mbase[over] = 1.2 * s[over]
    return case


def simulate(case: Case, scenario: Scenario, t_end: float = 8.0, shed_times=(), shed_fraction: float = 0.2) -> dict:
    """Trace of one scenario with every bus recorded; ``shed_fraction`` of the initial load at
    every controlled bus is shed just before each of ``shed_times`` (s, multiples of 0.1 s)."""
    sim = Simulator(case, batch=1, record="all")
    sim.reset([scenario])
    for t_shed in sorted(shed_times):
        sim.advance(round(t_shed - sim.t, 9))
        sim.shed(np.full((1, len(sim.controlled)), shed_fraction))
    sim.advance(round(t_end - sim.t, 9))
    return sim.trace()


@dataclasses.dataclass
class Aligned:
    """Our trace and GridPACK's on the same rows."""

    t: np.ndarray
    buses: list[int]
    v_ours: np.ndarray     # (n_t, n_bus) |V| pu
    v_ref: np.ndarray
    speed_ours: np.ndarray  # (n_t, n_gen) pu
    speed_ref: np.ndarray
    generators: list[int]


def align(trace: dict, head: list[str], data: np.ndarray) -> Aligned:
    buses = [int(c[1:]) for c in head if c.startswith("V") and c[1:].isdigit()]
    recorded = list(trace["buses"])
    ours = np.abs(trace["v"][:, [recorded.index(b) for b in buses], 0])
    ref = data[:, [head.index(f"V{b}") for b in buses]]
    n = min(len(ours), len(ref))
    if not np.allclose(trace["t"][:n], data[:n, 0], atol=1e-9):
        raise ValueError("time grids differ: run both with dt = 0.005 s")
    gens = [int(g) for g in trace["generators"]]
    speed_ref = data[:n, [head.index(f"spd_g{g}") for g in gens]]
    return Aligned(data[:n, 0], buses, ours[:n], ref[:n], trace["omega"][:n, :, 0], speed_ref, gens)


def outside_events(t: np.ndarray, events, width: float = 0.05) -> np.ndarray:
    """Mask of the rows not within ``width`` s after a switching event."""
    keep = np.ones(len(t), bool)
    for te in events:
        keep &= ~((t > te - 1e-9) & (t < te + width + 1e-9))
    return keep


def differences(a: Aligned, events) -> dict:
    """RMS and max |ΔV| outside 50 ms after each event, max rotor-speed difference."""
    keep = outside_events(a.t, events)
    err = np.abs(a.v_ours - a.v_ref)[keep]
    return {"v_rms": float(np.sqrt(np.mean(err**2))), "v_max": float(err.max()),
            "speed_max": float(np.abs(a.speed_ours - a.speed_ref).max())}

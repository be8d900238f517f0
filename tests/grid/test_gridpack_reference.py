"""Comparison with GridPACK reference runs of the 39-bus FIDVR case.

The runs live in ``../shared/reference/gridpack-runs`` (next to the repository; see its
README); the tests skip when they are absent. Row convention: row ``t = (k+1) dt`` is the
corrector-stage network solution of step k, a switching instant shows the left limit --
the same as our ``trace()``.

Reproducing GridPACK needs one setting of theirs: the GridPACK version that produced the
runs raised a machine's MBASE when its power-flow |S| exceeded it (generators 30 and 31
here). We found the factor 1.2 |S| by fitting the faulted response (rotor speeds match to
3e-4 with it, 1.5e-3 without); the current GridPACK source no longer does this, and our
simulator keeps the raw MBASE by default. ``gridpack_case`` applies the rule for the
comparison only.

With motors the two models differ by design (see ``exarl.grid.models.acmtblu1``):
GridPACK trips 80 % of the bus-504 motor thermally at 1.035 s from a current estimate
``(P - jQ)/V`` at V ~ 1e-11; ours computes the thermal input from the motor's bounded
current, so that part stays stalled and voltage at 504 recovers later.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import gzip
from pathlib import Path

import numpy as np
import pytest

from exarl.grid.case import load_case
from exarl.grid.powerflow import solve_power_flow
from exarl.grid.simulator import Scenario, Simulator

REF = Path(__file__).resolve().parents[2].parent / "shared" / "reference" / "gridpack-runs"
pytestmark = pytest.mark.skipif(not REF.is_dir(), reason="GridPACK reference runs not available")


def read(name):
    with gzip.open(REF / name, "rt") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], float)


def gridpack_case(motors=True):
    case = load_case("ieee39_gridpack")
    if not motors:
        case = dataclasses.replace(case, dynamics=[r for r in case.dynamics if r.model != "ACMTBLU1"])
    s = np.abs(solve_power_flow(case).s_gen) * case.base_mva
    case = copy.deepcopy(case)
    over = s > case.generators.mbase
    case.generators.mbase[over] = 1.2 * s[over]
    return case


def run(case, scenario, t_end=8.0):
    sim = Simulator(case, batch=1, record="all")
    sim.reset([scenario])
    sim.advance(t_end)
    return sim.trace()


def aligned(tr, head, data):
    buses = [int(c[1:]) for c in head if c.startswith("V") and c[1:].isdigit()]
    bn = list(tr["buses"])
    ours = np.abs(tr["v"][:, [bn.index(b) for b in buses], 0])
    theirs = data[:, [head.index(f"V{b}") for b in buses]]
    n = min(len(ours), len(theirs))
    np.testing.assert_allclose(tr["t"][:n], data[:n, 0], atol=1e-9)
    gens = list(tr["generators"])
    spd = tr["omega"][:n, :, 0]
    spd_ref = data[:n, [head.index(f"spd_g{g}") for g in gens]]
    return data[:n, 0], ours[:n], theirs[:n], spd, spd_ref, buses


def outside(t, events, width=0.05):
    m = np.ones(len(t), bool)
    for te in events:
        m &= ~((t > te - 1e-9) & (t < te + width + 1e-9))
    return m


@pytest.mark.parametrize("file,scenario,events", [
    ("nomotor_hadrecgen_fixed/a_bus4_dur0.08.csv.gz", Scenario(4, 1.0, 0.08), (1.0, 1.08)),
    ("nomotor_hadrecgen_fixed/d_nofault.csv.gz", Scenario(), ()),
])
def test_nomotor_matches_gridpack(file, scenario, events):
    head, data = read(file)
    t, ours, theirs, spd, spd_ref, _ = aligned(run(gridpack_case(motors=False), scenario), head, data)
    m = outside(t, events)
    err = np.abs(ours - theirs)[m]
    assert np.sqrt(np.mean(err ** 2)) <= 0.005
    assert err.max() <= 0.02
    assert np.abs(spd - spd_ref).max() <= 1e-3


def test_motor_case_agrees_until_gridpacks_thermal_trip():
    head, data = read("motor_fixed/a_bus4_dur0.08.csv.gz")
    mh, md = read("motor_fixed/a_bus4_dur0.08_motorstate.csv.gz")
    tr = run(gridpack_case(), Scenario(4, 1.0, 0.08), t_end=3.0)
    t, ours, theirs, _, _, buses = aligned(tr, head, data)
    pre = t <= 1.08
    assert np.abs(ours - theirs)[pre].max() < 0.02          # pre-fault and during the fault
    # GridPACK: part A (80 %) of the 504 motor trips thermally at 1.035 s during the fault
    k = np.argmin(np.abs(md[:, 0] - 1.04))
    assert md[k, mh.index("FthA_504")] == 0.0
    # ours keeps it stalled: more load at 504, lower voltage there after clearing
    late = (t > 1.5) & (t < 3.0)
    i504 = buses.index(504)
    assert (theirs[late, i504] - ours[late, i504]).mean() > 0.05
    # bus 518 (its motor keeps running in both) stays close
    i518 = buses.index(518)
    assert np.abs(ours[late, i518] - theirs[late, i518]).mean() < 0.05

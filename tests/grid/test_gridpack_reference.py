"""Comparison with GridPACK reference runs of the 39-bus FIDVR case.

The runs live in ``../shared/reference/gridpack-runs`` (next to the repository; see its
README); the tests skip when they are absent. Row convention: row ``t = (k+1) dt`` is the
corrector-stage network solution of step k, a switching instant shows the left limit --
the same as our ``trace()``.

The comparison uses ``gridpack_case`` (machine MBASE as GridPACK ran it, see
:mod:`exarl.grid.validation.gridpack_reference`).

With motors the two models differ by design (see ``exarl.grid.models.acmtblu1``):
GridPACK trips 80 % of the bus-504 motor thermally at 1.035 s from a current estimate
``(P - jQ)/V`` at V ~ 1e-11; ours computes the thermal input from the motor's bounded
current, so that part stays stalled and voltage at 504 recovers later.
"""

from __future__ import annotations

import numpy as np
import pytest

from exarl.grid.simulator import Scenario
from exarl.grid.validation.gridpack_reference import (DEFAULT_DIR as REF, align, differences, gridpack_case,
                                                      read_run, simulate)

pytestmark = pytest.mark.skipif(not REF.is_dir(), reason="GridPACK reference runs not available")


@pytest.mark.parametrize("file,scenario,events", [
    ("nomotor_hadrecgen_fixed/a_bus4_dur0.08.csv.gz", Scenario(4, 1.0, 0.08), (1.0, 1.08)),
    ("nomotor_hadrecgen_fixed/d_nofault.csv.gz", Scenario(), ()),
])
def test_nomotor_matches_gridpack(file, scenario, events):
    head, data = read_run(REF / file)
    diff = differences(align(simulate(gridpack_case(motors=False), scenario), head, data), events)
    assert diff["v_rms"] <= 0.005
    assert diff["v_max"] <= 0.02
    assert diff["speed_max"] <= 1e-3


def test_motor_case_agrees_until_gridpacks_thermal_trip():
    head, data = read_run(REF / "motor_fixed/a_bus4_dur0.08.csv.gz")
    mh, md = read_run(REF / "motor_fixed/a_bus4_dur0.08_motorstate.csv.gz")
    a = align(simulate(gridpack_case(), Scenario(4, 1.0, 0.08), t_end=3.0), head, data)
    t, ours, theirs, buses = a.t, a.v_ours, a.v_ref, a.buses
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

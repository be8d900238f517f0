"""The simulator's traces against saved reference numbers (``data/simulator_traces.npz``).

The reference is written in single precision by this file's :func:`run` (``python
tests/grid/test_trace_regression.py``). It was first written by the numpy implementation that
preceded the compiled kernel (commit 9343523) and rewritten when the motor/shed-load network
solution became a converged Newton solve with each A/C motor's stall branch decided per step
(those moved the 39-bus traces by at most 0.013 pu, at a fault's switching steps, RMS 1.1e-4
pu; the same motors stall). Every case runs six scenarios for 5 s: no fault,
bolted faults at buses 4, 15, 16 and 21 of 0.05 / 0.08 s, with the A/C motors stalling, and
with shedding (the FIDVR test's 2 x 20 % and random steps every 0.1 s). A change of the
integrator, the network solution or a model that moves any recorded bus voltage by more
than 1e-6 pu fails here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from exarl.grid.case_json import load_case
from exarl.grid.scenario import Scenario
from exarl.grid.simulator import Simulator

DATA = Path(__file__).parent / "data" / "simulator_traces.npz"
CASES = ("ieee39_gridpack", "ieee39_rlgc_nomotor", "ieee39_rlgc")
BUSES = (4, 15, 16, 21, 504, 507, 508, 518)
SCENARIOS = (Scenario(), Scenario(4, 1.0, 0.08), Scenario(4, 1.0, 0.08), Scenario(15, 1.0, 0.05),
             Scenario(21, 1.0, 0.08), Scenario(16, 1.0, 0.05))
T_END, DT, CONTROL = 5.0, 0.005, 0.1
TOL = 1e-6


def shedding() -> np.ndarray:
    """(n_control, B, 3) shed fractions applied at the start of every 0.1 s."""
    rng = np.random.default_rng(7)
    n = round(T_END / CONTROL)
    f = rng.uniform(0.0, 0.2, (n, len(SCENARIOS), 3)) * (rng.random((n, len(SCENARIOS), 3)) < 0.3)
    f[:15] = 0.0                                  # nothing before 1.5 s ...
    f[:, :2] = 0.0                                # ... and never in scenarios 0 and 1
    f[:, 2] = 0.0
    f[[11, 12], 2] = 0.2                          # scenario 2: 20 % at 1.1 s and 1.2 s
    return f


def run(name: str) -> dict:
    """Traces of the scenarios of one case: ``v`` (n_steps, n_bus, B) complex (pu), speed
    deviation ``omega`` (n_steps, n_gen, B) (pu), final ``runA`` (B, n_motor) and ``diverged`` (B,)."""
    sim = Simulator(load_case(name), batch=len(SCENARIOS), dt=DT, record=list(BUSES))
    sim.reset(list(SCENARIOS))
    for f in shedding():
        sim.shed(f)
        obs = sim.advance(CONTROL)
    tr = sim.trace()
    return {"v": tr["v"], "omega": tr["omega"] - 1.0, "runA": obs["motor"].get("runA", np.zeros((len(SCENARIOS), 0))),
            "diverged": obs["diverged"]}


@pytest.fixture(scope="module")
def reference():
    if not DATA.is_file():
        pytest.skip(f"{DATA} missing")
    return dict(np.load(DATA))


@pytest.mark.parametrize("name", CASES)
def test_traces_match_the_reference(reference, name):
    out = run(name)
    v_ref = reference[f"{name}/v"]
    assert out["v"].shape == v_ref.shape
    dv = np.abs(out["v"] - v_ref).max()
    assert dv <= TOL, f"max |dV| = {dv:.3g} pu"
    assert np.abs(out["omega"] - reference[f"{name}/omega"]).max() <= TOL
    np.testing.assert_array_equal(out["runA"], reference[f"{name}/runA"])
    np.testing.assert_array_equal(out["diverged"], reference[f"{name}/diverged"])


def test_reference_exercises_stalls_and_shedding(reference):
    """The reference has stalled motors (bus-4 faults) and shedding-dependent voltages."""
    run_a = reference["ieee39_gridpack/runA"]
    assert run_a[1].min() == 0.0 and run_a[0].min() == 1.0
    v = np.abs(reference["ieee39_gridpack/v"])
    assert np.abs(v[:, :, 2] - v[:, :, 1]).max() > 0.05      # shedding moved the voltages


def _stored(key: str, a: np.ndarray) -> np.ndarray:
    """Traces in single precision (rounding <= 6e-8 pu, far below TOL): a smaller file."""
    return a.astype(np.complex64 if a.dtype.kind == "c" else np.float32) if key in ("v", "omega") else a


if __name__ == "__main__":
    np.savez_compressed(DATA, **{f"{n}/{k}": _stored(k, v) for n in CASES for k, v in run(n).items()})
    print(f"wrote {DATA}")

"""Simulator behaviour: flat start, batching, events, divergence masking, FIDVR."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from exarl.grid import kernel
from exarl.grid.case_json import load_case
from exarl.grid.network import BOLTED_FAULT, PortNetwork
from exarl.grid.simulator import Scenario, Simulator


@pytest.fixture(scope="module")
def gridpack():
    return load_case("ieee39_gridpack")


@pytest.mark.parametrize("name", ["ieee39_gridpack", "ieee39_rlgc", "ieee39_rlgc_nomotor"])
def test_no_fault_is_flat_for_8s(name):
    sim = Simulator(load_case(name), batch=1, record="all")
    assert sim.init_mismatch < 1e-6
    sim.advance(8.0)
    v = np.abs(sim.trace()["v"][:, :, 0])
    assert np.abs(v - v[0]).max() < 1e-4
    assert np.abs(v[0] - np.abs(sim.pf.v)).max() < 1e-6
    assert not sim.diverged.any()


def test_batched_equals_single(gridpack):
    scen = [Scenario(4, 1.0, 0.08), Scenario(), Scenario(15, 1.0, 0.05)]
    big = Simulator(gridpack, batch=3, record=True)
    big.reset(scen)
    big.advance(1.6)
    for k, s in enumerate(scen):
        one = Simulator(gridpack, batch=1, record=True)
        one.reset([s])
        one.advance(1.6)
        np.testing.assert_allclose(one.trace()["v"][:, :, 0], big.trace()["v"][:, :, k], rtol=0, atol=1e-10)
        np.testing.assert_allclose(one.x[:, 0], big.x[:, k], rtol=0, atol=1e-10)


def test_same_seed_same_run(gridpack):
    runs = []
    for _ in range(2):
        sim = Simulator(gridpack, batch=2)
        sim.reset([Scenario(4, 1.0, 0.05), Scenario(21, 1.0, 0.08)])
        runs.append(sim.advance(1.5)["v"])
    np.testing.assert_array_equal(runs[0], runs[1])


def test_fault_switching_follows_row_convention(gridpack):
    sim = Simulator(gridpack, batch=1, record=[4])
    sim.reset([Scenario(4, 1.0, 0.08)])
    sim.advance(1.2)
    tr = sim.trace()
    v4 = np.abs(tr["v"][:, 0, 0])
    t = tr["t"]
    at = lambda s: v4[np.argmin(np.abs(t - s))]  # noqa: E731
    assert at(1.0) > 0.9 and at(1.005) < 1e-3 and at(1.08) < 1e-3 and at(1.085) > 0.8


def test_diverged_scenario_is_flagged_and_frozen(gridpack):
    ref = Simulator(gridpack, batch=1)
    ref.reset([Scenario(4, 1.0, 0.08)])
    ref.advance(0.5)
    sim = Simulator(gridpack, batch=3)
    sim.reset([Scenario(4, 1.0, 0.08)] * 3)
    sim.advance(0.25)
    sim.x[0, 1] = np.nan                  # scenario 1 blows up
    sim.x[sim.state_rows("GENSAL", "eqp"), 2] += 50.0   # scenario 2: absurd field flux -> |V| > 5 pu
    obs = sim.advance(0.25)
    assert obs["diverged"].tolist() == [False, True, True]
    assert sim.diverged_at[1] == pytest.approx(0.255)
    np.testing.assert_allclose(obs["v"][0], ref.observation()["v"][0], atol=1e-12)
    frozen = sim.x[:, 2].copy()
    sim.advance(0.1)
    np.testing.assert_array_equal(sim.x[:, 2], frozen)
    assert np.all(np.isfinite(sim.observation()["v"][0]))


def test_shed_is_cumulative_and_capped(gridpack):
    sim = Simulator(gridpack, batch=2)
    sim.reset([Scenario()] * 2)
    p0 = sim.observation()["motor"]["p_mw"].copy()
    applied = sim.shed(np.array([[0.2, 0.0, 0.5], [0.0, 0.0, 0.0]]))
    np.testing.assert_allclose(applied[0], [0.2, 0.0, 0.5])
    applied = sim.shed(np.array([[0.9, 0.1, 0.6], [0.0, 0.0, 0.0]]))
    np.testing.assert_allclose(applied[0], [0.8, 0.1, 0.5])
    obs = sim.advance(0.01)
    np.testing.assert_allclose(obs["load_fraction"][0], [0.0, 0.9, 0.0])
    np.testing.assert_allclose(obs["motor"]["p_mw"][0, 1], 0.9 * p0[0, 1], rtol=2e-3)
    assert obs["motor"]["p_mw"][0, 0] == 0.0
    # less load -> higher voltage at the shed bus; the unshed scenario is untouched
    assert obs["v"][0, 0] > obs["v"][1, 0]
    with pytest.raises(ValueError):
        sim.shed(np.array([[-0.1, 0, 0], [0, 0, 0]]))


def test_reset_checks_batch(gridpack):
    sim = Simulator(gridpack, batch=2)
    with pytest.raises(ValueError, match="2 scenarios"):
        sim.reset([Scenario()])


def test_sherman_morrison_fault_matrix(gridpack):
    y = gridpack.ybus() + np.diag(np.full(gridpack.n_bus, 0.5 - 2j))
    ports = np.array([0, 3, 7, 20])
    net = PortNetwork(y, ports, ports[:3])
    k = 5
    yf = y.copy()
    yf[k, k] += BOLTED_FAULT
    ref = sla.inv(yf)[np.ix_(ports, ports[:3])]
    np.testing.assert_allclose(net.z(k), ref, rtol=1e-7, atol=1e-12)


def _recovery(v, t, t_clear):
    """(fails envelope, time after clearing when v stays >= level) per level."""
    levels = {0.8: 0.33, 0.9: 0.5, 0.95: 1.5}
    out = {}
    fails = False
    for lv, lim in levels.items():
        below = np.flatnonzero((v < lv) & (t > t_clear))
        t_ok = (t[below[-1]] - t_clear + 0.005) if len(below) else 0.0
        out[lv] = t_ok
        fails |= t_ok > lim
    return fails, out


def test_fidvr_delayed_recovery_and_shedding_helps(gridpack):
    sim = Simulator(gridpack, batch=3, record=True)
    sim.reset([Scenario(4, 1.0, 0.08), Scenario(4, 1.0, 0.08), Scenario(4, 1.0, 0.05)])
    sim.advance(1.18)
    sim.shed(np.array([[0, 0, 0], [0.2, 0.2, 0.2], [0, 0, 0]]))
    sim.advance(0.1)
    sim.shed(np.array([[0, 0, 0], [0.2, 0.2, 0.2], [0, 0, 0]]))
    obs = sim.advance(2.72)
    tr = sim.trace()
    t = tr["t"]
    v504 = np.abs(tr["v"][:, 0, :])
    # motors at 504 and 507 stall (both parts) in the unshed 0.08 s case
    assert obs["motor"]["runA"][0, :2].tolist() == [0.0, 0.0]
    fails, _ = _recovery(v504[:, 0], t, 1.08)
    assert fails
    # shedding 2 x 20 % recovers faster and higher
    late = t > 2.0
    assert v504[late, 1].min() > v504[late, 0].min() + 0.05
    assert not obs["diverged"].any()


def test_network_residual_says_how_converged_the_motor_solution_is():
    """``network_residual``: the residual the motor/shed-load solution left. None without
    motors; on the 39-bus case with its A/C motors every solution converges to ``NL_TOL`` with
    the default limit of Newton updates, so a higher limit changes nothing; with one update
    per solve some are left unconverged (the fault's switching steps)."""
    faults = [Scenario(b, 1.0, 0.08) for b in (4, 15)]
    res, v = {}, {}
    for name, iters in (("ieee39_rlgc_nomotor", 20), ("ieee39_gridpack", 1), ("ieee39_gridpack", 20),
                        ("ieee39_gridpack", 40)):
        sim = Simulator(load_case(name), batch=2, nl_iters=iters, record=True)
        sim.reset(faults)
        sim.advance(3.0)
        res[name, iters], v[name, iters] = sim.network_residual, sim.trace()["v"]
    assert np.all(res["ieee39_rlgc_nomotor", 20] == 0.0)
    assert np.all(res["ieee39_gridpack", 20] <= kernel.NL_TOL)
    np.testing.assert_array_equal(v["ieee39_gridpack", 20], v["ieee39_gridpack", 40])
    assert res["ieee39_gridpack", 1].max() > 1e3 * kernel.NL_TOL
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="nl_iters"):
            Simulator(load_case("ieee39_rlgc"), nl_iters=bad)

"""Batched phasor-domain transient simulator (positive sequence, fixed step).

``B`` scenarios advance together. The state is one array ``x[n_vars, B]``; every model
type owns a contiguous block of rows, viewed as ``(n_states, n_devices, B)``. Each step
is a modified-Euler (Heun) predictor-corrector with the network solved at both stages,
as in GridPACK's ``dsf`` (PSS/E-style "alternating" solution)::

    V0 = net(x);   f0 = f(x, V0);   xp = x + dt f0
    V1 = net(xp);  f1 = f(xp, V1);  x  = x + dt/2 (f0 + f1)
    motor relays and timers updated with |V1|;  V1 is the reported voltage at t + dt

Events act between steps: a bolted fault at ``fault_start`` switches the topology for
the steps that start in ``[fault_start, fault_start + duration)``; ``shed`` scales the
controlled loads before the next step. A scenario whose state turns non-finite or whose
voltage exceeds 5 pu is flagged in ``diverged`` and frozen; the others go on.

>>> from exarl.grid.case import load_case
>>> sim = Simulator(load_case("ieee39_gridpack"), batch=2)          # doctest: +SKIP
>>> obs = sim.reset([Scenario(4, 1.0, 0.08), Scenario()])          # doctest: +SKIP
>>> obs = sim.advance(2.0); obs["v"].shape                          # doctest: +SKIP
(2, 4)
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from exarl.grid.case import Case
from exarl.grid.errors import CaseError
from exarl.grid.models import EXCITERS, GENERATORS, GOVERNORS, LOADS
from exarl.grid.models.base import build_params
from exarl.grid.network import PortNetwork, small_solve
from exarl.grid.powerflow import solve_power_flow
from exarl.grid.psse import MODEL_KIND
from exarl.grid.scenario import Scenario

__all__ = ["Simulator", "Scenario"]

OMEGA_B = 2.0 * np.pi * 60.0


@dataclass
class _Block:
    """One model type's devices and its rows of the state vector."""

    model: object
    p: dict
    where: list
    dev: np.ndarray      # index of the owning generator (exciter/governor/generator) or motor
    off: int
    ns: int
    n: int

    def view(self, x: np.ndarray) -> np.ndarray:
        """The block's rows of ``x`` (n_vars, B) as a (n_states, n, B) view (memoised)."""
        cache = self.__dict__.setdefault("_views", {})
        v = cache.get(id(x))
        if v is None or v.base is not x and v.base is not x.base:
            v = x[self.off:self.off + self.ns * self.n].reshape(self.ns, self.n, x.shape[1])
            cache[id(x)] = v
        return v


class Simulator:
    """Batched transient simulation of a case with a fixed step.

    Parameters
    ----------
    case : Case
        Network, loads, generators and dynamic records (:func:`exarl.grid.case.load_case`).
    batch : int
        Number of scenarios ``B``.
    dt : float
        Integration step (s).
    observe : sequence of int
        Bus numbers whose ``|V|`` goes into the observations.
    controlled : sequence of int
        Bus numbers whose loads :meth:`shed` acts on (motor and static part alike).
    record : bool or sequence of int or "all"
        Record traces each step: ``True`` records the observed buses, a list those buses,
        ``"all"`` every bus; see :meth:`trace`.
    overrides : mapping, optional
        ``{model: {param: value}}`` replacing dyr values for every device of the model.
    nl_iters : int
        Iterations of the motor/shed-load solution per network solve.
    """

    def __init__(self, case: Case, batch: int = 1, dt: float = 0.005, *,
                 observe: Sequence[int] = (504, 507, 508, 518),
                 controlled: Sequence[int] = (504, 507, 518),
                 record: bool | Sequence[int] | str = False,
                 overrides: Mapping[str, Mapping[str, float]] | None = None,
                 nl_iters: int = 2, pf=None):
        if batch < 1:
            raise ValueError(f"batch must be >= 1, got {batch}")
        self.case, self.B, self.dt, self.nl_iters = case, int(batch), float(dt), int(nl_iters)
        overrides = {k.upper(): dict(v) for k, v in (overrides or {}).items()}
        self.pf = pf if pf is not None else solve_power_flow(case)
        sb = case.base_mva
        v0 = self.pf.v
        nb = case.n_bus
        self.observe = np.array([case.bus_index(b) for b in observe], int)
        self.controlled = np.array([case.bus_index(b) for b in controlled], int)
        if record is True:
            rec = self.observe
        elif record is False or record is None:
            rec = np.zeros(0, int)
        elif isinstance(record, str) and record == "all":
            rec = np.arange(nb)
        else:
            rec = np.array([case.bus_index(b) for b in record], int)
        self._record = record is not False and record is not None
        self.record_buses = rec

        # --- generators and their controls --------------------------------------------
        g = case.generators
        on = np.flatnonzero(g.status)
        self.gen_bus = g.bus[on]
        self.gen_numbers = case.bus_numbers[self.gen_bus]
        self.gen_ids = g.id[on]
        self.mbase = g.mbase[on].astype(float)
        gkey = {(int(case.bus_numbers[g.bus[k]]), str(g.id[k])): j for j, k in enumerate(on)}
        s_gen = self.pf.s_gen[on]
        by_kind: dict[str, dict[str, list]] = {"machine": {}, "exciter": {}, "governor": {}, "load": {}}
        for r in case.dynamics:
            kind = MODEL_KIND.get(r.model)
            if kind is None:
                raise CaseError(f"dynamic model {r.model} is not supported", source=r.source)
            by_kind[kind].setdefault(r.model, []).append(r)
        n_gen = len(on)
        machine_of = -np.ones(n_gen, int)
        self._blocks_gen, self._blocks_exc, self._blocks_gov, self._blocks_mot = [], [], [], []
        off = 0

        def block(model, recs, dev, extra=None):
            nonlocal off
            where = [f"bus {r.bus} id {r.id} ({r.source})" for r in recs]
            p = build_params(model.NAME, model.PARAMS, [{**r.params, **(extra[i] if extra else {})} for i, r in enumerate(recs)],
                             where, overrides.get(model.NAME))
            b = _Block(model, p, where, np.asarray(dev, int), off, len(model.STATES), len(recs))
            off += b.ns * b.n
            return b

        for name, recs in by_kind["machine"].items():
            if name not in GENERATORS:
                raise CaseError(f"machine model {name} is not implemented", source=recs[0].source)
            dev = []
            for r in recs:
                j = gkey.get((r.bus, r.id))
                if j is None:
                    raise CaseError(f"{name} record for a generator not in service / not in the raw file", source=r.source)
                dev.append(j)
            machine_of[dev] = 1
            extra = [{"ra": float(g.ra[on[j]]), "xs": float(g.xs[on[j]])} for j in dev]
            self._blocks_gen.append(block(GENERATORS[name], recs, dev, extra))
        missing = np.flatnonzero(machine_of < 0)
        if len(missing):
            raise CaseError("generators without a machine model: "
                            + ", ".join(f"bus {self.gen_numbers[j]} id {self.gen_ids[j]}" for j in missing))
        for fam, reg, out in (("exciter", EXCITERS, self._blocks_exc), ("governor", GOVERNORS, self._blocks_gov)):
            for name, recs in by_kind[fam].items():
                if name not in reg:
                    raise CaseError(f"{fam} model {name} is not implemented", source=recs[0].source)
                dev = []
                for r in recs:
                    j = gkey.get((r.bus, r.id))
                    if j is None:
                        raise CaseError(f"{name} record for a generator not in service", source=r.source)
                    dev.append(j)
                out.append(block(reg[name], recs, dev))

        # --- loads: static admittance + motors ------------------------------------------
        ld = case.loads
        vm0 = np.abs(v0)
        lon = ld.status.astype(bool)
        vb = vm0[ld.bus]
        s_load = ((ld.p + 1j * ld.q) + (ld.ip + 1j * ld.iq) * vb + (ld.g - 1j * ld.b) * vb ** 2) * lon
        s_static = s_load.copy()
        motor_loads = []
        for name, recs in by_kind["load"].items():
            if name not in LOADS:
                raise CaseError(f"load model {name} is not implemented", source=recs[0].source)
            dev, s_m = [], []
            for r in recs:
                li = case.load_index(r.bus, r.id)
                frac = float(ld.motor_fraction[li])
                if not lon[li] or frac <= 0:
                    continue
                dev.append(li)
                s_m.append(frac * s_load[li].real)
            if not dev:
                continue
            motor_loads.append((name, [r for r in recs if case.load_index(r.bus, r.id) in dev], dev, np.array(s_m)))
        self.motor_bus = np.zeros(0, int)
        for name, recs, dev, pm_ in motor_loads:
            b = block(LOADS[name], recs, dev)
            self._blocks_mot.append(b)
            self.motor_bus = np.concatenate([self.motor_bus, ld.bus[dev]])
        n_x = off
        self.n_x = n_x
        self.motor_numbers = case.bus_numbers[self.motor_bus]

        # --- initial state ----------------------------------------------------------------
        x0 = np.zeros((n_x, 1))
        efd0 = np.full((n_gen, 1), np.nan)
        pm0 = np.full((n_gen, 1), np.nan)
        self._ygen = np.zeros((n_gen, 1), complex)   # Norton admittance, system base
        for b in self._blocks_gen:
            v = v0[self.gen_bus[b.dev]][:, None]
            s = (s_gen[b.dev] * sb / self.mbase[b.dev])[:, None]
            if hasattr(b.model, "check"):
                bad = b.model.check(b.p)
                if bad:
                    raise CaseError("; ".join(f"{b.where[i]}: {m}" for i, m in bad), record=b.model.NAME)
            xi, e0, p0 = b.model.init(b.p, v, s)
            b.view(x0)[...] = xi
            efd0[b.dev] = np.nan if e0 is None else e0
            pm0[b.dev] = p0
            self._ygen[b.dev] = b.model.admittance(b.p) * (self.mbase[b.dev] / sb)[:, None]
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            for b in self._blocks_exc:
                if np.any(np.isnan(efd0[b.dev])):
                    raise CaseError(f"{b.model.NAME} on a machine without field (GENCLS)", record=b.model.NAME)
                b.view(x0)[...] = b.model.init(b.p, efd0[b.dev], vm0[self.gen_bus[b.dev]][:, None], b.where)
            for b in self._blocks_gov:
                b.view(x0)[...] = b.model.init(b.p, pm0[b.dev], b.where)
        self.init_warnings = [str(w.message) for w in caught]
        self._efd0, self._pm0 = efd0, pm0
        self._motor_d0 = []
        k = 0
        self._motor_slices = []
        for b, (name, recs, dev, pmot) in zip(self._blocks_mot, motor_loads):
            q_m = pmot * np.tan(np.arccos(np.clip(b.p["CompPF"][:, 0], 1e-6, 1.0)))
            xi, d = b.model.init(b.p, (pmot + 0j)[:, None], vm0[ld.bus[dev]][:, None], sb, b.where)
            b.view(x0)[...] = xi
            self._motor_d0.append(d)
            s_static[dev] -= pmot + 1j * q_m
            self._motor_slices.append(slice(k, k + b.n))
            k += b.n
        self.n_motor = k
        self.x0 = x0
        ystatic = np.conj(s_static) / vm0[ld.bus] ** 2
        ybus_load = np.bincount(ld.bus, weights=ystatic.real, minlength=nb) + 1j * np.bincount(ld.bus, weights=ystatic.imag, minlength=nb)
        self.p_load0 = np.bincount(ld.bus, weights=s_load.real, minlength=nb)  # initial P per bus (pu)

        # --- network ports ------------------------------------------------------------------
        nl_bus = np.unique(np.concatenate([self.motor_bus, self.controlled]))
        inj = list(dict.fromkeys(list(self.gen_bus) + list(nl_bus)))
        ports = list(dict.fromkeys(inj + list(self.observe) + list(self.record_buses)))
        self.inj_bus = np.array(inj, int)
        self.port_bus = np.array(ports, int)
        pos = {b: i for i, b in enumerate(ports)}
        self._gport = np.array([pos[b] for b in self.gen_bus], int)
        self._nlport = np.array([pos[b] for b in nl_bus], int)
        self._mport = np.array([pos[b] for b in self.motor_bus], int)
        self._oport = np.array([pos[b] for b in self.observe], int)
        self._rport = np.array([pos[b] for b in self.record_buses], int)
        self._cg = np.zeros((len(inj), n_gen))
        self._cg[self._gport, np.arange(n_gen)] = 1.0
        nlpos = {b: i for i, b in enumerate(nl_bus)}
        self._cm = np.zeros((len(nl_bus), self.n_motor))
        self._cm[[nlpos[b] for b in self.motor_bus], np.arange(self.n_motor)] = 1.0
        self._ctrl_nl = np.array([nlpos[b] for b in self.controlled], int)
        self._nl_inj = np.array([inj.index(b) for b in nl_bus], int)
        self._eye_nl = np.eye(len(nl_bus))[:, :, None]
        self._ys_ctrl = ybus_load[self.controlled][:, None]    # static admittance at controlled buses
        ctrl_index = {b: i for i, b in enumerate(self.controlled)}
        self._motor_ctrl = np.array([ctrl_index.get(b, -1) for b in self.motor_bus], int)
        y = case.ybus() + np.diag(ybus_load)
        np.add.at(y, (self.gen_bus, self.gen_bus), self._ygen[:, 0])
        self.net = PortNetwork(y, self.port_bus, self.inj_bus)
        self._topo_keys = [-1]
        self._work = [{} for _ in self._blocks_gen]
        self._cm_identity = self._cm.shape[0] == self._cm.shape[1] and np.array_equal(self._cm, np.eye(self._cm.shape[0]))
        self.reset([Scenario()] * self.B)

    # ------------------------------------------------------------------------------------
    # public API
    # ------------------------------------------------------------------------------------

    def reset(self, scenarios: Sequence[Scenario]) -> dict:
        """Start ``B`` new episodes at t = 0 from the power-flow point; returns observations."""
        scenarios = list(scenarios)
        if len(scenarios) != self.B:
            raise ValueError(f"reset needs {self.B} scenarios (the batch size), got {len(scenarios)}")
        self.scenarios = scenarios
        codes, k_on, k_off = [], [], []
        for s in scenarios:
            if s.has_fault:
                fb = self.case.bus_index(int(s.fault_bus))
                if fb not in self._topo_keys:
                    self._topo_keys.append(fb)
                codes.append(self._topo_keys.index(fb))
                k_on.append(int(round(s.fault_start / self.dt)))
                k_off.append(int(round(s.fault_end / self.dt)))
            else:
                codes.append(0)
                k_on.append(-1)
                k_off.append(-1)
        self._zlist = [self.net.z(k) for k in self._topo_keys]
        self._fault_code = np.array(codes, int)
        self._k_on, self._k_off = np.array(k_on), np.array(k_off)
        self._topo = None
        self.k = 0
        for b in self._blocks_gen + self._blocks_exc + self._blocks_gov + self._blocks_mot:
            b.__dict__.pop("_views", None)
        self.x = np.ascontiguousarray(np.repeat(self.x0, self.B, axis=1))
        self._efd_b = np.repeat(self._efd0, self.B, axis=1)
        self._pm_b = np.repeat(self._pm0, self.B, axis=1)
        self._buf = {n: np.zeros_like(self.x) for n in ("xp", "f0", "f1", "prev")}
        self.motor_d = [{k: np.repeat(v, self.B, axis=1) for k, v in d.items()} for d in self._motor_d0]
        self.online = np.ones((len(self.controlled), self.B))
        self.diverged = np.zeros(self.B, bool)
        self.diverged_at = np.full(self.B, np.nan)
        self._set_topology(0)
        self._vnl = None
        iters, self.nl_iters = self.nl_iters, max(self.nl_iters, 8)
        self.v = self._solve(self.x)
        self.nl_iters = iters
        self._theta0 = np.angle(self.v[self._mport]) if self.n_motor else None
        self._switched = False
        self.init_mismatch = float(np.max(np.abs(self.v - self.pf.v[self.port_bus][:, None])))
        self._trace = {k: [] for k in ("t", "v", "omega", "delta", "pe", "motor_p", "motor_q")} if self._record else None
        return self.observation()

    @property
    def t(self) -> float:
        """Simulated time (s)."""
        return self.k * self.dt

    def shed(self, fractions) -> np.ndarray:
        """Remove ``fractions`` (B, n_controlled) of the *initial* load at the controlled buses.

        Static and motor parts are scaled alike; the total removed is capped at 100 %.
        Returns the fractions actually removed (B, n_controlled).
        """
        f = np.asarray(fractions, float)
        if f.shape != (self.B, len(self.controlled)):
            raise ValueError(f"shed fractions must have shape {(self.B, len(self.controlled))}, got {f.shape}")
        if np.any(f < 0) or not np.all(np.isfinite(f)):
            raise ValueError("shed fractions must be finite and >= 0 (fraction of the initial load to remove)")
        new = np.maximum(self.online - f.T, 0.0)
        new = np.where(self.diverged, self.online, new)
        applied = (self.online - new).T
        self.online = new
        return applied

    def advance(self, duration: float) -> dict:
        """Integrate ``duration`` seconds (a whole number of steps); returns observations."""
        n = int(round(duration / self.dt))
        if abs(n * self.dt - duration) > 1e-9:
            raise ValueError(f"duration {duration} is not a multiple of dt = {self.dt}")
        with np.errstate(all="ignore"):
            for _ in range(n):
                self._step()
        return self.observation()

    def observation(self) -> dict:
        """Observations, scenario-major: ``v`` (B, n_observe) |V| pu, ``load_fraction``
        (B, n_controlled), ``motor`` dict of (B, n_motor) arrays, ``t``, ``diverged`` (B,)."""
        motor = {}
        if self.n_motor:
            for key in ("runA", "runB", "fthA", "fthB", "kcon"):
                motor[key] = np.concatenate([d[key] for d in self.motor_d], axis=0).T.copy()
            motor["p_mw"] = (self._motor_power().real * self.case.base_mva).T
        return {"t": self.t, "v": np.abs(self.v[self._oport]).T, "load_fraction": self.online.T.copy(),
                "motor": motor, "diverged": self.diverged.copy()}

    def trace(self) -> dict:
        """Recorded traces, time-major: ``t`` (n_steps,), ``v`` (n_steps, n_rec, B) complex
        bus voltages, ``omega`` / ``delta`` (n_steps, n_gen, B) speed (pu) and rotor angle
        (rad), ``pe`` (n_steps, n_gen, B) generator output P + jQ (pu system base),
        ``motor_p`` / ``motor_q`` (n_steps, n_motor, B) (MW, Mvar)."""
        if self._trace is None:
            raise RuntimeError("construct the Simulator with record=... to record traces")
        out = {k: np.asarray(v) for k, v in self._trace.items()}
        out["buses"] = self.case.bus_numbers[self.record_buses]
        out["generators"] = self.gen_numbers
        out["motors"] = self.motor_numbers
        return out

    # ------------------------------------------------------------------------------------
    # internals
    # ------------------------------------------------------------------------------------

    def _set_topology(self, k: int) -> None:
        """Select each scenario's network for the step starting at step index ``k``."""
        faulted = (self._k_on <= k) & (k < self._k_off)
        topo = np.where(faulted, self._fault_code, 0)
        if self._topo is not None and np.array_equal(topo, self._topo):
            self._switched = False
            return
        self._switched = self._topo is not None
        self._changed = np.ones(self.B, bool) if self._topo is None else topo != self._topo
        self._topo = topo
        u = np.unique(topo)
        if len(u) == 1:
            self._z, self._zb = self._zlist[u[0]], None
            z = self._z
            self._znn = z[np.ix_(self._nlport, self._nl_inj)]
            self._zpn = z[:, self._nl_inj]
            self._znn_t = self._znn[:, :, None]
        else:
            self._z, self._zb = None, np.stack(self._zlist)[topo]
            z = self._zb
            self._znn = z[:, self._nlport][:, :, self._nl_inj]
            self._zpn = z[:, :, self._nl_inj]
            self._znn_t = np.ascontiguousarray(self._znn.transpose(1, 2, 0))

    @staticmethod
    def _bmul(z, i):
        """``z @ i`` per scenario: z (p, q) shared or (B, p, q); i (q, B) -> (p, B)."""
        if z.ndim == 2:
            return z @ i
        return np.matmul(z, i.T[:, :, None])[:, :, 0].T

    def _motor_fonline(self):
        ext = np.vstack([self.online, np.ones((1, self.B))])
        return ext[self._motor_ctrl]

    def _motor_admittance(self, x, vmag_m):
        """(n_motor, B) equivalent admittance of every motor, system base."""
        out = np.empty((self.n_motor, self.B), complex)
        fon = self._motor_fonline()
        for b, d, sl in zip(self._blocks_mot, self.motor_d, self._motor_slices):
            out[sl] = b.model.admittance(b.p, d, vmag_m[sl], b.view(x)[1], fon[sl])
        return out

    def _motor_power(self):
        vm = np.abs(self.v[self._mport])
        y = self._motor_admittance(self.x, vm)
        return np.conj(y) * vm * vm

    def _nl_admittance(self, x, vn):
        """(n_nl, B) admittance of motors + shed correction at the nonlinear buses."""
        vmag = np.abs(vn)
        y = np.zeros(vn.shape, complex)
        if self.n_motor and self._cm_identity:
            y = self._motor_admittance(x, vmag)
        elif self.n_motor:
            y = self._cm @ self._motor_admittance(x, self._cm.T @ vmag) + 0j
        if len(self.controlled):
            y[self._ctrl_nl] -= (1.0 - self.online) * self._ys_ctrl
        return y

    def _solve(self, x):
        """Port voltages (n_port, B) complex for state ``x`` in the current topology.

        Generators are linear Norton sources. Motors and shed static loads are
        voltage-dependent admittances ``Y(|V|)`` at the nonlinear buses: each of the
        ``nl_iters`` passes evaluates Y at the latest voltages and solves the small
        per-scenario system ``(I + Z_nn diag(Y)) V_n = V_lin`` exactly.
        """
        ig = np.empty((len(self.gen_bus), self.B), complex)
        for b, w in zip(self._blocks_gen, self._work):
            w.clear()
            ig[b.dev] = self._ygen[b.dev] * b.model.source(b.p, b.view(x), w)
        iinj = self._cg @ ig
        z = self._z if self._z is not None else self._zb
        v = self._bmul(z, iinj)
        if len(self._nlport) == 0:
            return v
        vlin = v[self._nlport]
        vn = vlin if self._vnl is None else self._vnl
        eye = self._eye_nl
        znn = self._znn_t
        for _ in range(self.nl_iters):
            y = self._nl_admittance(x, vn)
            a = eye + znn * y[None, :, :]
            vn = small_solve(a, vlin)
        inl = -y * vn
        self._vnl = vn
        return v + self._bmul(self._zpn, inl)

    def _rhs(self, x, v, fbus, dx):
        vg = v[self._gport]
        vt = np.abs(vg)
        n_gen = len(self.gen_bus)
        efd = self._efd_b
        pm = self._pm_b
        omega = np.empty((n_gen, self.B))
        for b in self._blocks_gen:
            omega[b.dev] = b.view(x)[1]
        for b in self._blocks_exc:
            efd[b.dev] = b.model.efd(b.p, b.view(x))
            b.model.derivatives(b.p, b.view(x), vt[b.dev], b.view(dx))
        for b in self._blocks_gov:
            pm[b.dev] = b.model.pm(b.p, b.view(x), omega[b.dev])
            b.model.derivatives(b.p, b.view(x), omega[b.dev], b.view(dx))
        for b, w in zip(self._blocks_gen, self._work):
            b.model.derivatives(b.p, b.view(x), vg[b.dev], efd[b.dev], pm[b.dev], b.view(dx), w)
        if self.n_motor:
            vm = np.abs(v[self._mport])
            for b, d, sl in zip(self._blocks_mot, self.motor_d, self._motor_slices):
                b.model.derivatives(b.p, b.view(x), d, vm[sl], fbus[sl], b.view(dx))

    def _fbus(self, theta_new, theta_old, x):
        if not self.n_motor:
            return None
        dth = np.angle(np.exp(1j * (theta_new - theta_old)))
        f = 1.0 + dth / (OMEGA_B * self.dt)
        return f

    def _step(self) -> None:
        x, dt = self.x, self.dt
        xp, f0, f1, prev = (self._buf[k] for k in ("xp", "f0", "f1", "prev"))
        self._set_topology(self.k)
        prev[...] = x
        v0 = self._solve(x)
        fb0 = None
        if self.n_motor:
            th0 = np.angle(v0[self._mport])
            fb0 = self._fbus(th0, self._theta0, x)
            if self._switched:
                fm = np.concatenate([b.view(x)[1] for b in self._blocks_mot], axis=0)
                fb0 = np.where(self._changed, fm, fb0)
        self._rhs(x, v0, fb0, f0)
        np.multiply(f0, dt, out=xp)
        xp += x
        v1 = self._solve(xp)
        fb1 = self._fbus(np.angle(v1[self._mport]), th0, xp) if self.n_motor else None
        self._rhs(xp, v1, fb1, f1)
        f0 += f1
        f0 *= 0.5 * dt
        x += f0
        self.k += 1
        if self.n_motor:
            vm1 = np.abs(v1[self._mport])
            for b, d, sl in zip(self._blocks_mot, self.motor_d, self._motor_slices):
                b.model.update_discrete(b.p, b.view(x), d, vm1[sl], dt)
            self._theta0 = th0
        bad = ~np.all(np.isfinite(x), axis=0) | ~np.all(np.isfinite(v1), axis=0) | np.any(np.abs(v1) > 5.0, axis=0)
        new_bad = bad & ~self.diverged
        if np.any(new_bad):
            self.diverged_at[new_bad] = self.t
            self.diverged |= new_bad
        if np.any(self.diverged):
            x[:, self.diverged] = prev[:, self.diverged]
            v1 = np.where(self.diverged, self.v, v1)
            if self._vnl is not None:
                self._vnl = np.where(self.diverged, np.nan_to_num(self._vnl), self._vnl)
        self.v = v1
        if self._trace is not None:
            self._record_step(x, v1)

    def _record_step(self, x, v):
        tr = self._trace
        tr["t"].append(self.t)
        tr["v"].append(v[self._rport].copy())
        n_gen = len(self.gen_bus)
        om = np.empty((n_gen, self.B))
        de = np.empty((n_gen, self.B))
        pe = np.empty((n_gen, self.B), complex)
        vg = v[self._gport]
        for b in self._blocks_gen:
            xv = b.view(x)
            om[b.dev] = 1.0 + xv[1]
            de[b.dev] = xv[0]
            i = self._ygen[b.dev] * (b.model.source(b.p, xv) - vg[b.dev])
            pe[b.dev] = vg[b.dev] * np.conj(i)
        tr["omega"].append(om)
        tr["delta"].append(de)
        tr["pe"].append(pe)
        if self.n_motor:
            s = self._motor_power() * self.case.base_mva
            tr["motor_p"].append(s.real)
            tr["motor_q"].append(s.imag)

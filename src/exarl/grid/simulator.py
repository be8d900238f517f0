"""Batched phasor-domain transient simulator (positive sequence, fixed step).

``B`` scenarios advance together. The state is one array ``x[n_vars, B]``; every model
type owns a contiguous block of rows, viewed as ``(n_states, n_devices, B)``. Each step
is a modified-Euler (Heun) predictor-corrector with the network solved at both stages,
as in GridPACK's ``dsf`` (PSS/E-style "alternating" solution)::

    V0 = net(x);   f0 = f(x, V0);   xp = x + dt f0
    V1 = net(xp);  f1 = f(xp, V1);  x  = x + dt/2 (f0 + f1)
    motor relays and timers updated with |V1|;  V1 is the reported voltage at t + dt

Cost: at the batch sizes of interest every numpy call is cheap and there are many, so
the step is organised to make few of them: generator sources go to the port voltages in
one product (``Z_g = Z C_g diag(y_gen)`` per topology), parameters are expanded to
(n, B) once per reset (:meth:`_Block.broadcast`), motor factors that depend only on the
discrete state are formed once per step, and a motor's voltage terms once per voltage.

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
from functools import cached_property
from typing import Mapping, Sequence

import numpy as np

from exarl.grid.case import Case
from exarl.grid.errors import CaseError
from exarl.grid.models import EXCITERS, GENERATORS, GOVERNORS, LOADS
from exarl.grid.models.base import build_params
from exarl.grid.network import BOLTED_FAULT, PortNetwork, solve_unit_plus_diag
from exarl.grid.powerflow import solve_power_flow
from exarl.grid.psse import MODEL_KIND
from exarl.grid.scenario import Scenario

__all__ = ["Simulator", "Scenario"]

OMEGA_B = 2.0 * np.pi * 60.0
_TWO_PI = 2.0 * np.pi


@dataclass
class _Block:
    """One model type's devices and its rows of the state vector.

    ``pb`` (set by :meth:`Simulator.reset`) is :attr:`p` expanded to the batch
    (:meth:`broadcast`); the step passes it to the model functions.
    """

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

    @cached_property
    def sel(self):
        """``dev`` as a slice when it is a contiguous range (indexing gives a view), else ``dev``."""
        return _as_slice(self.dev)

    def broadcast(self, batch: int) -> dict:
        """The parameters with every (n, 1) array expanded to a contiguous (n, B) copy.

        Same values as :attr:`p`; an operation between arrays of equal shape skips
        numpy's broadcasting set-up, which at these sizes costs more than the arithmetic.
        """
        return {k: np.ascontiguousarray(np.broadcast_to(v, (self.n, batch)))
                if isinstance(v, np.ndarray) and v.shape == (self.n, 1) else v for k, v in self.p.items()}


def _as_slice(idx):
    """An integer index array as the equivalent slice when it is a contiguous increasing run."""
    idx = np.asarray(idx, int)
    if idx.ndim == 1 and idx.size and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        return slice(int(idx[0]), int(idx[0]) + idx.size)
    return idx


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
    fault_admittance : complex
        Shunt admittance of a bus fault, pu system base (default bolted, ``-j 1e9``;
        ``1 / (rf + j xf)`` reproduces ANDES's ``Fault``).
    """

    def __init__(self, case: Case, batch: int = 1, dt: float = 0.005, *,
                 observe: Sequence[int] = (504, 507, 508, 518),
                 controlled: Sequence[int] = (504, 507, 518),
                 record: bool | Sequence[int] | str = False,
                 overrides: Mapping[str, Mapping[str, float]] | None = None,
                 nl_iters: int = 2, pf=None, fault_admittance: complex = BOLTED_FAULT):
        if batch < 1:
            raise ValueError(f"batch must be >= 1, got {batch}")
        self.case, self.B, self.dt, self.nl_iters = case, int(batch), float(dt), int(nl_iters)
        self.fault_admittance = complex(fault_admittance)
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

        def generators_of(name, recs):
            """Index of the in-service generator each record belongs to."""
            dev = [gkey.get((r.bus, r.id)) for r in recs]
            for r, j in zip(recs, dev):
                if j is None:
                    raise CaseError(f"{name} record for a generator not in service / not in the raw file",
                                    source=r.source)
            return dev

        for name, recs in by_kind["machine"].items():
            if name not in GENERATORS:
                raise CaseError(f"machine model {name} is not implemented", source=recs[0].source)
            dev = generators_of(name, recs)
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
                out.append(block(reg[name], recs, generators_of(name, recs)))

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
        self._ys_ctrl = ybus_load[self.controlled][:, None]    # static admittance at controlled buses
        ctrl_index = {b: i for i, b in enumerate(self.controlled)}
        self._motor_ctrl = np.array([ctrl_index.get(b, -1) for b in self.motor_bus], int)
        y = case.ybus() + np.diag(ybus_load)
        np.add.at(y, (self.gen_bus, self.gen_bus), self._ygen[:, 0])
        self.net = PortNetwork(y, self.port_bus, self.inj_bus)
        self._topo_keys = [-1]
        self._work = [{} for _ in self._blocks_gen]
        self._cm_identity = self._cm.shape[0] == self._cm.shape[1] and np.array_equal(self._cm, np.eye(self._cm.shape[0]))
        # hot-path indices as slices where they are contiguous (views instead of copies)
        self._gport_s, self._mport_s = _as_slice(self._gport), _as_slice(self._mport)
        self._nlport_s, self._ctrl_nl_s = _as_slice(self._nlport), _as_slice(self._ctrl_nl)
        self._oport_s = _as_slice(self._oport)
        self._blocks_all = self._blocks_gen + self._blocks_exc + self._blocks_gov + self._blocks_mot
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
        self._zlist = [self.net.z(k, self.fault_admittance) for k in self._topo_keys]
        # generator sources straight to port voltages: Zg = Z[:, inj] C_g diag(y_gen)
        self._zglist = [(z @ self._cg) * self._ygen[:, 0] for z in self._zlist]
        self._fault_code = np.array(codes, int)
        self._k_on, self._k_off = np.array(k_on), np.array(k_off)
        self._topo_events = {int(k) for k in np.concatenate([self._k_on, self._k_off]) if k >= 0}
        self._topo = None
        self.k = 0
        for b in self._blocks_all:
            b.__dict__.pop("_views", None)
            b.pb = b.broadcast(self.B)
        self.x = np.ascontiguousarray(np.repeat(self.x0, self.B, axis=1))
        self._efd_b = np.repeat(self._efd0, self.B, axis=1)
        self._pm_b = np.repeat(self._pm0, self.B, axis=1)
        self._omega_b = np.zeros((len(self.gen_bus), self.B))
        self._e_b = np.zeros((len(self.gen_bus), self.B), complex)
        self._buf = {n: np.zeros_like(self.x) for n in ("xp", "f0", "f1", "prev")}
        self._ones_x = np.ones(self.x.size)
        self._views = {n: self._block_views(a) for n, a in (("x", self.x), *self._buf.items())}
        self.motor_d = [{k: np.repeat(v, self.B, axis=1) for k, v in d.items()} for d in self._motor_d0]
        self.online = np.ones((len(self.controlled), self.B))
        self._shed_changed()
        self.diverged = np.zeros(self.B, bool)
        self.diverged_at = np.full(self.B, np.nan)
        self._any_diverged = False
        self._set_topology(0)
        self._vnl = None
        self._vt_memo = None
        iters, self.nl_iters = self.nl_iters, max(self.nl_iters, 8)
        self._refresh_motor_weights()
        self.v = self._solve(self._views["x"])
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
        self._shed_changed()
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
                ds = [d[key] for d in self.motor_d]
                motor[key] = (ds[0] if len(ds) == 1 else np.concatenate(ds, axis=0)).T.copy()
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
        """Select each scenario's network for the step starting at step index ``k``.

        The topology only changes at a fault's first or clearing step (``_topo_events``).
        """
        if self._topo is not None and k not in self._topo_events:
            self._switched = False
            return
        faulted = (self._k_on <= k) & (k < self._k_off)
        topo = np.where(faulted, self._fault_code, 0)
        if self._topo is not None and np.array_equal(topo, self._topo):
            self._switched = False
            return
        self._switched = self._topo is not None
        self._changed = np.ones(self.B, bool) if self._topo is None else topo != self._topo
        self._topo = topo
        u = np.unique(topo)
        n_nl = len(self._nlport)
        if len(u) == 1:
            self._z, self._zb = self._zlist[u[0]], None
            z = self._z
            self._zg = self._zglist[u[0]]
            self._znn = z[np.ix_(self._nlport, self._nl_inj)]
            self._zpn = z[:, self._nl_inj]
            self._znn_t = np.ascontiguousarray(np.broadcast_to(self._znn[:, :, None], (n_nl, n_nl, self.B)))
        else:
            self._z, self._zb = None, np.stack(self._zlist)[topo]
            z = self._zb
            self._zg = np.stack(self._zglist)[topo]
            self._znn = z[:, self._nlport][:, :, self._nl_inj]
            self._zpn = z[:, :, self._nl_inj]
            self._znn_t = np.ascontiguousarray(self._znn.transpose(1, 2, 0))

    @staticmethod
    def _bmul(z, i):
        """``z @ i`` per scenario: z (p, q) shared or (B, p, q); i (q, B) -> (p, B)."""
        if z.ndim == 2:
            return z @ i
        return np.matmul(z, i.T[:, :, None])[:, :, 0].T

    def _block_views(self, a: np.ndarray) -> tuple:
        """Per-family lists of every block's (n_states, n, B) view of ``a`` (n_vars, B)."""
        return tuple([b.view(a) for b in blocks] for blocks in
                     (self._blocks_gen, self._blocks_exc, self._blocks_gov, self._blocks_mot))

    def _shed_changed(self) -> None:
        """Quantities derived from ``online``: motor online fractions, shed-load admittance."""
        ext = np.vstack([self.online, np.ones((1, self.B))])
        self._fon = ext[self._motor_ctrl]
        self._shedding = bool(np.any(self.online < 1.0))
        self._yshed = -(1.0 - self.online) * self._ys_ctrl

    def _refresh_motor_weights(self) -> None:
        """Per-motor factors of the admittance that depend only on discrete state and shedding."""
        self._motor_w = [b.model.weights(b.pb, d, self._fon[sl])
                         for b, d, sl in zip(self._blocks_mot, self.motor_d, self._motor_slices)]

    def _motor_voltage(self, vn):
        """Motor |V| (n_motor, B) for the nonlinear-bus voltages ``vn`` (n_nl, B), and each
        motor block's voltage terms (``voltage_terms``), memoised on the ``vn`` object: a
        solve's solution is also the derivatives' voltage and the next solve's first guess."""
        memo = self._vt_memo
        if memo is not None and memo[0] is vn:
            return memo[1], memo[2]
        vmag = np.abs(vn)
        vm = vmag if self._cm_identity else self._cm.T @ vmag
        vts = [b.model.voltage_terms(b.pb, vm[sl]) for b, sl in zip(self._blocks_mot, self._motor_slices)]
        self._vt_memo = (vn, vm, vts)
        return vm, vts

    def _motor_admittance(self, mviews, vmag_m, weights=None, vts=None):
        """(n_motor, B) equivalent admittance of every motor, system base."""
        weights = self._motor_w if weights is None else weights
        vts = [None] * len(self._blocks_mot) if vts is None else vts
        if len(self._blocks_mot) == 1:
            b = self._blocks_mot[0]
            return b.model.admittance_w(b.pb, weights[0], vmag_m, mviews[0][1], vts[0])
        out = np.empty((self.n_motor, self.B), complex)
        for b, w, xb, sl, vt in zip(self._blocks_mot, weights, mviews, self._motor_slices, vts):
            out[sl] = b.model.admittance_w(b.pb, w, vmag_m[sl], xb[1], vt)
        return out

    def _motor_power(self):
        vm = np.abs(self.v[self._mport_s])
        w = [b.model.weights(b.pb, d, self._fon[sl])
             for b, d, sl in zip(self._blocks_mot, self.motor_d, self._motor_slices)]
        y = self._motor_admittance(self._views["x"][3], vm, w)
        return np.conj(y) * vm * vm

    def _nl_admittance(self, mviews, vn):
        """(n_nl, B) admittance of motors + shed correction at the nonlinear buses."""
        if self.n_motor:
            vm, vts = self._motor_voltage(vn)
            y = self._motor_admittance(mviews, vm, vts=vts)
            if not self._cm_identity:
                y = self._cm @ y + 0j
        else:
            y = np.zeros(vn.shape, complex)
        if self._shedding:
            y[self._ctrl_nl_s] += self._yshed
        return y

    def _solve(self, xv):
        """Port voltages (n_port, B) complex for the state whose block views are ``xv``.

        Generators are linear Norton sources: ``V_lin = Z_g E`` with ``Z_g = Z C_g
        diag(y_gen)`` per topology, one product. Motors and shed static loads are
        voltage-dependent admittances ``Y(|V|)`` at the nonlinear buses: each of the
        ``nl_iters`` passes evaluates Y at the latest voltages and solves the small
        per-scenario system ``(I + Z_nn diag(Y)) V_n = V_lin`` exactly.
        """
        e = self._e_b
        for b, xb, w in zip(self._blocks_gen, xv[0], self._work):
            w.clear()
            e[b.sel] = b.model.source(b.pb, xb, w)
        v = self._bmul(self._zg, e)
        if len(self._nlport) == 0:
            return v
        vlin = v[self._nlport_s]
        if not self.n_motor and not self._shedding:
            self._vnl = vlin                 # no nonlinear admittance: V_n = V_lin exactly
            return v
        vn = vlin if self._vnl is None else self._vnl
        # without motors Y does not depend on V: one pass gives what every further one would
        for _ in range(self.nl_iters if self.n_motor else 1):
            y = self._nl_admittance(xv[3], vn)
            vn = solve_unit_plus_diag(self._znn_t, y, vlin)
        self._vnl = vn
        return v - self._bmul(self._zpn, y * vn)

    def _rhs(self, xv, v, vn, fbus, dxv):
        """Fill the derivative blocks ``dxv`` for the state views ``xv``, port voltages ``v``
        and nonlinear-bus voltages ``vn`` (the motors' terminal voltages)."""
        vg = v[self._gport_s]
        vt = np.abs(vg)
        efd, pm, omega = self._efd_b, self._pm_b, self._omega_b
        gx, ex, gvx, mx = xv
        gd, ed, gvd, md = dxv
        for b, xb in zip(self._blocks_gen, gx):
            omega[b.sel] = xb[1]
        for b, xb, db in zip(self._blocks_exc, ex, ed):
            sel = b.sel
            efd[sel] = b.model.efd(b.pb, xb)
            b.model.derivatives(b.pb, xb, vt[sel], db)
        for b, xb, db in zip(self._blocks_gov, gvx, gvd):
            om = omega[b.sel]
            pm[b.sel] = b.model.pm(b.pb, xb, om)
            b.model.derivatives(b.pb, xb, om, db)
        for b, xb, db, w in zip(self._blocks_gen, gx, gd, self._work):
            sel = b.sel
            b.model.derivatives(b.pb, xb, vg[sel], efd[sel], pm[sel], db, w)
        if self.n_motor:
            vm, vts = self._motor_voltage(vn)
            for b, xb, db, d, sl, vt in zip(self._blocks_mot, mx, md, self.motor_d, self._motor_slices, vts):
                b.model.derivatives(b.pb, xb, d, vm[sl], fbus[sl], db, vt)

    def _fbus(self, theta_new, theta_old):
        """Bus frequency (pu) seen by the motors from the angle change over one step."""
        dth = theta_new - theta_old
        if not np.abs(dth).max() <= np.pi:
            dth -= _TWO_PI * np.rint(dth / _TWO_PI)      # wrap to [-pi, pi]
        return 1.0 + dth / (OMEGA_B * self.dt)

    def _step(self) -> None:
        """One modified-Euler step of every scenario (see the module docstring)."""
        x, dt = self.x, self.dt
        xp, f0, f1, xn = (self._buf[k] for k in ("xp", "f0", "f1", "prev"))
        vx, vxp, vf0, vf1 = (self._views[k] for k in ("x", "xp", "f0", "f1"))
        self._set_topology(self.k)
        if self.n_motor:
            self._refresh_motor_weights()
        v0 = self._solve(vx)
        fb0 = None
        if self.n_motor:
            v0m = v0[self._mport_s]
            th0 = np.arctan2(v0m.imag, v0m.real)          # np.angle, without its Python wrapper
            fb0 = self._fbus(th0, self._theta0)
            if self._switched:
                fm = np.concatenate([xb[1] for xb in vx[3]], axis=0)
                fb0 = np.where(self._changed, fm, fb0)
        self._rhs(vx, v0, self._vnl, fb0, vf0)
        np.multiply(f0, dt, out=xp)
        xp += x
        v1 = self._solve(vxp)
        if self.n_motor:
            v1m = v1[self._mport_s]
            fb1 = self._fbus(np.arctan2(v1m.imag, v1m.real), th0)
        else:
            fb1 = None
        self._rhs(vxp, v1, self._vnl, fb1, vf1)
        f0 += f1
        f0 *= 0.5 * dt
        np.add(x, f0, out=xn)               # the new state goes to the spare buffer: the
        self.x, self._buf["prev"] = xn, x   # old one stays intact for _freeze_diverged
        self._views["x"], self._views["prev"] = self._views["prev"], vx
        prev, x = x, xn
        self.k += 1
        if self.n_motor:
            vm1 = np.abs(v1m)
            for b, xb, d, sl in zip(self._blocks_mot, self._views["x"][3], self.motor_d, self._motor_slices):
                b.model.update_discrete(b.pb, xb, d, vm1[sl], dt)
            self._theta0 = th0
        # divergence: the cheap whole-batch test (a finite sum means every entry is finite)
        # settles the common case; the per-scenario test runs only when it fails
        if self._any_diverged or not (np.abs(v1).max() <= 5.0 and np.isfinite(x.reshape(-1) @ self._ones_x)):
            v1 = self._freeze_diverged(x, v1, prev)
        self.v = v1
        if self._trace is not None:
            self._record_step(x, v1)

    def _freeze_diverged(self, x, v1, prev):
        """Flag scenarios whose state is non-finite or |V| > 5 pu; restore their last state."""
        bad = ~np.all(np.isfinite(x), axis=0) | ~np.all(np.isfinite(v1), axis=0) | np.any(np.abs(v1) > 5.0, axis=0)
        new_bad = bad & ~self.diverged
        if np.any(new_bad):
            self.diverged_at[new_bad] = self.t
            self.diverged |= new_bad
        self._any_diverged = bool(np.any(self.diverged))
        if self._any_diverged:
            x[:, self.diverged] = prev[:, self.diverged]
            v1 = np.where(self.diverged, self.v, v1)
            if self._vnl is not None:
                self._vnl = np.where(self.diverged, np.nan_to_num(self._vnl), self._vnl)
        return v1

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

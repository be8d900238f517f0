"""Batched phasor-domain transient simulator (positive sequence, fixed step).

``B`` scenarios advance together. Each step is a modified-Euler (Heun) predictor-corrector
with the network solved at both stages, as in GridPACK's ``dsf`` (PSS/E-style
"alternating" solution)::

    V0 = net(x);   f0 = f(x, V0);   xp = x + dt f0
    V1 = net(xp);  f1 = f(xp, V1);  x  = x + dt/2 (f0 + f1)
    motor relays and timers updated with |V1|;  V1 is the reported voltage at t + dt

This class sets a case up (power flow, model parameters, initial states, port-reduced
network per topology) and keeps the batch's state; the stepping is the compiled
:mod:`exarl.grid.kernel`, one call per :meth:`advance` for the whole batch and segment.
The state of device ``j`` of a model type occupies ``len(STATES)`` consecutive rows of
``x`` (n_x, B) (:meth:`state_rows`).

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

from exarl.grid import kernel
from exarl.grid.case import Case
from exarl.grid.errors import CaseError
from exarl.grid.models import EXCITERS, GENERATORS, GOVERNORS, LOADS, kind
from exarl.grid.models.base import build_params
from exarl.grid.network import BOLTED_FAULT, PortNetwork
from exarl.grid.powerflow import solve_power_flow
from exarl.grid.psse import MODEL_KIND
from exarl.grid.scenario import Scenario

__all__ = ["Simulator", "Scenario"]

#: motor observations (discrete variables) reported by :meth:`Simulator.observation`
MOTOR_OBSERVED = ("runA", "runB", "fthA", "fthB", "kcon")


@dataclass
class _Block:
    """One model type's devices: parameters ``p`` (each (n, 1)), owning generator or load
    ``dev`` (n,), and the first row ``off`` of its states (device j: ``off + j ns``)."""

    model: object
    family: str
    p: dict
    where: list
    dev: np.ndarray
    off: int

    @property
    def n(self) -> int:
        return len(self.dev)

    @property
    def ns(self) -> int:
        return len(self.model.STATES)

    def rows(self, state: int = 0) -> np.ndarray:
        """Rows of ``x`` holding state number ``state`` of every device (n,)."""
        return self.off + np.arange(self.n) * self.ns + state

    def place(self, x0: np.ndarray, xi: np.ndarray) -> None:
        """Write the model's initial states ``xi`` (ns, n, 1) into ``x0`` (n_x, 1)."""
        for k in range(self.ns):
            x0[self.rows(k), 0] = xi[k, :, 0]


def _family(blocks: Sequence[_Block], by_dev: bool = False) -> kernel.Family:
    """The kernel's arrays of a family's devices, in block order, or ordered by ``dev`` if
    ``by_dev`` (the machines: row i is generator i's model)."""
    rows = [(b, j) for b in blocks for j in range(b.n)]
    coefs = [b.model.pack(b.p) for b in blocks]
    n_c = max([c.shape[1] for c in coefs], default=1)
    coef = np.zeros((len(rows), n_c))
    kinds, devs, offs, nss = (np.zeros(len(rows), np.int64) for _ in range(4))
    i = 0
    for b, c in zip(blocks, coefs):
        sl = slice(i, i + b.n)
        coef[sl, :c.shape[1]] = c
        kinds[sl], devs[sl], offs[sl], nss[sl] = kind(b.family, b.model.NAME), b.dev, b.rows(0), b.ns
        i += b.n
    if by_dev:
        perm = np.argsort(devs, kind="stable")
        kinds, devs, offs, nss, coef = kinds[perm], devs[perm], offs[perm], nss[perm], coef[perm]
    return kernel.Family(kinds, devs, offs, nss, np.ascontiguousarray(coef))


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
        self.pf = pf if pf is not None else solve_power_flow(case)
        self.observe = np.array([case.bus_index(b) for b in observe], int)
        self.controlled = np.array([case.bus_index(b) for b in controlled], int)
        if record is True:
            rec = self.observe
        elif record is False or record is None:
            rec = np.zeros(0, int)
        elif isinstance(record, str) and record == "all":
            rec = np.arange(case.n_bus)
        else:
            rec = np.array([case.bus_index(b) for b in record], int)
        self._record = record is not False and record is not None
        self.record_buses = rec
        self._build_blocks({k.upper(): dict(v) for k, v in (overrides or {}).items()})
        self._init_machines()
        ybus_load = self._init_loads()
        self._build_network(ybus_load)
        self.reset([Scenario()] * self.B)

    # ------------------------------------------------------------------------------------
    # set-up
    # ------------------------------------------------------------------------------------

    def _build_blocks(self, overrides: dict) -> None:
        """Model blocks of the machines, their controls and the motors; state rows."""
        case, g = self.case, self.case.generators
        on = np.flatnonzero(g.status)
        self.gen_bus, self.gen_ids, self.mbase = g.bus[on], g.id[on], g.mbase[on].astype(float)
        self.gen_numbers = case.bus_numbers[self.gen_bus]
        gkey = {(int(case.bus_numbers[g.bus[k]]), str(g.id[k])): j for j, k in enumerate(on)}
        by_kind: dict[str, dict[str, list]] = {"machine": {}, "exciter": {}, "governor": {}, "load": {}}
        for r in case.dynamics:
            kind_ = MODEL_KIND.get(r.model)
            if kind_ is None:
                raise CaseError(f"dynamic model {r.model} is not supported", source=r.source)
            by_kind[kind_].setdefault(r.model, []).append(r)
        self._n_x = 0

        def block(model, family, recs, dev, extra=None):
            where = [f"bus {r.bus} id {r.id} ({r.source})" for r in recs]
            p = build_params(model.NAME, model.PARAMS, [{**r.params, **(extra[i] if extra else {})}
                                                        for i, r in enumerate(recs)], where, overrides.get(model.NAME))
            b = _Block(model, family, p, where, np.asarray(dev, int), self._n_x)
            self._n_x += b.ns * b.n
            return b

        def generators_of(name, recs):
            """Index of the in-service generator each record belongs to."""
            dev = [gkey.get((r.bus, r.id)) for r in recs]
            for r, j in zip(recs, dev):
                if j is None:
                    raise CaseError(f"{name} record for a generator not in service / not in the raw file",
                                    source=r.source)
            return dev

        self._blocks_gen, self._blocks_exc, self._blocks_gov = [], [], []
        machine_of = -np.ones(len(on), int)
        for name, recs in by_kind["machine"].items():
            if name not in GENERATORS:
                raise CaseError(f"machine model {name} is not implemented", source=recs[0].source)
            dev = generators_of(name, recs)
            machine_of[dev] = 1
            extra = [{"ra": float(g.ra[on[j]]), "xs": float(g.xs[on[j]])} for j in dev]
            self._blocks_gen.append(block(GENERATORS[name], "generator", recs, dev, extra))
        missing = np.flatnonzero(machine_of < 0)
        if len(missing):
            raise CaseError("generators without a machine model: "
                            + ", ".join(f"bus {self.gen_numbers[j]} id {self.gen_ids[j]}" for j in missing))
        for fam, reg, out in (("exciter", EXCITERS, self._blocks_exc), ("governor", GOVERNORS, self._blocks_gov)):
            for name, recs in by_kind[fam].items():
                if name not in reg:
                    raise CaseError(f"{fam} model {name} is not implemented", source=recs[0].source)
                out.append(block(reg[name], fam, recs, generators_of(name, recs)))
        self._blocks_mot = [block(LOADS[name], "load", recs, dev) for name, recs, dev in self._motor_records(by_kind)]
        self.motor_bus = np.concatenate([self.case.loads.bus[b.dev] for b in self._blocks_mot] + [np.zeros(0, int)])
        self.motor_numbers = case.bus_numbers[self.motor_bus]
        self.n_motor = len(self.motor_bus)
        first = np.cumsum([0] + [b.n for b in self._blocks_mot])
        self._motor_slices = [(b, slice(k, k + b.n)) for b, k in zip(self._blocks_mot, first)]
        self.n_x = self._n_x

    def _motor_records(self, by_kind) -> list:
        """``(model name, records, load indices)`` of the dynamic loads in service with a
        motor share."""
        case, ld = self.case, self.case.loads
        out = []
        for name, recs in by_kind["load"].items():
            if name not in LOADS:
                raise CaseError(f"load model {name} is not implemented", source=recs[0].source)
            keep = [(r, case.load_index(r.bus, r.id)) for r in recs]
            keep = [(r, li) for r, li in keep if ld.status[li] and ld.motor_fraction[li] > 0]
            if keep:
                out.append((name, [r for r, _ in keep], [li for _, li in keep]))
        return out

    def _init_machines(self) -> None:
        """Initial machine, exciter and governor states from the power flow; Norton admittances."""
        sb, v0, n_gen = self.case.base_mva, self.pf.v, len(self.gen_bus)
        s_gen = self.pf.s_gen[np.flatnonzero(self.case.generators.status)]
        self.x0 = np.zeros((self.n_x, 1))
        efd0, pm0 = np.full((n_gen, 1), np.nan), np.full((n_gen, 1), np.nan)
        self._ygen = np.zeros((n_gen, 1), complex)   # Norton admittance, system base
        for b in self._blocks_gen:
            if hasattr(b.model, "check"):
                bad = b.model.check(b.p)
                if bad:
                    raise CaseError("; ".join(f"{b.where[i]}: {m}" for i, m in bad), record=b.model.NAME)
            s = (s_gen[b.dev] * sb / self.mbase[b.dev])[:, None]
            xi, e0, p0 = b.model.init(b.p, v0[self.gen_bus[b.dev]][:, None], s)
            b.place(self.x0, xi)
            efd0[b.dev] = np.nan if e0 is None else e0
            pm0[b.dev] = p0
            self._ygen[b.dev] = b.model.admittance(b.p) * (self.mbase[b.dev] / sb)[:, None]
        vm0 = np.abs(v0)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            for b in self._blocks_exc:
                if np.any(np.isnan(efd0[b.dev])):
                    raise CaseError(f"{b.model.NAME} on a machine without field (GENCLS)", record=b.model.NAME)
                b.place(self.x0, b.model.init(b.p, efd0[b.dev], vm0[self.gen_bus[b.dev]][:, None], b.where))
            for b in self._blocks_gov:
                b.place(self.x0, b.model.init(b.p, pm0[b.dev], b.where))
        self.init_warnings = [str(w.message) for w in caught]
        self._efd0, self._pm0 = efd0[:, 0], pm0[:, 0]

    def _init_loads(self) -> np.ndarray:
        """Initial motor states and discrete variables; returns the static load admittance
        per bus (n_bus,) complex (the motors' initial consumption taken out)."""
        case, ld, sb = self.case, self.case.loads, self.case.base_mva
        vm0 = np.abs(self.pf.v)
        vb = vm0[ld.bus]
        s_load = ((ld.p + 1j * ld.q) + (ld.ip + 1j * ld.iq) * vb + (ld.g - 1j * ld.b) * vb ** 2) * ld.status.astype(bool)
        s_static = s_load.copy()
        n_d = max([len(b.model.DISCRETE) for b in self._blocks_mot], default=0)
        self._d0 = np.zeros((self.n_motor, n_d))
        k = 0
        for b in self._blocks_mot:
            pmot = ld.motor_fraction[b.dev] * s_load[b.dev].real
            q_m = pmot * np.tan(np.arccos(np.clip(b.p["CompPF"][:, 0], 1e-6, 1.0)))
            xi, d = b.model.init(b.p, (pmot + 0j)[:, None], vm0[ld.bus[b.dev]][:, None], sb, b.where)
            b.place(self.x0, xi)
            self._d0[k:k + b.n, :d.shape[1]] = d
            s_static[b.dev] -= pmot + 1j * q_m
            k += b.n
        ystatic = np.conj(s_static) / vm0[ld.bus] ** 2
        nb = case.n_bus
        self.p_load0 = np.bincount(ld.bus, weights=s_load.real, minlength=nb)  # initial P per bus (pu)
        return (np.bincount(ld.bus, weights=ystatic.real, minlength=nb)
                + 1j * np.bincount(ld.bus, weights=ystatic.imag, minlength=nb))

    def _build_network(self, ybus_load: np.ndarray) -> None:
        """Ports (injections, observed and recorded buses) and the port-reduced network."""
        nl_bus = np.unique(np.concatenate([self.motor_bus, self.controlled]))
        inj = list(dict.fromkeys(list(self.gen_bus) + list(nl_bus)))
        ports = list(dict.fromkeys(inj + list(self.observe) + list(self.record_buses)))
        self.inj_bus, self.port_bus = np.array(inj, int), np.array(ports, int)
        pos = {b: i for i, b in enumerate(ports)}
        nlpos = {b: i for i, b in enumerate(nl_bus)}
        ctrl_index = {b: i for i, b in enumerate(self.controlled)}
        self._oport = np.array([pos[b] for b in self.observe], int)
        self._rport = np.array([pos[b] for b in self.record_buses], np.int64)
        self._nl_inj = np.array([inj.index(b) for b in nl_bus], int)
        self._cg = np.zeros((len(inj), len(self.gen_bus)))
        self._cg[[pos[b] for b in self.gen_bus], np.arange(len(self.gen_bus))] = 1.0
        self._ports = dict(
            gport=np.array([pos[b] for b in self.gen_bus], np.int64),
            nlport=np.array([pos[b] for b in nl_bus], np.int64),
            mport=np.array([pos[b] for b in self.motor_bus], np.int64),
            m_nl=np.array([nlpos[b] for b in self.motor_bus], np.int64),
            ctrl_nl=np.array([nlpos[b] for b in self.controlled], np.int64),
            ys_ctrl=np.ascontiguousarray(ybus_load[self.controlled], complex),
            motor_ctrl=np.array([ctrl_index.get(b, -1) for b in self.motor_bus], np.int64),
            ygen=np.ascontiguousarray(self._ygen[:, 0]))
        y = self.case.ybus() + np.diag(ybus_load)
        np.add.at(y, (self.gen_bus, self.gen_bus), self._ygen[:, 0])
        self.net = PortNetwork(y, self.port_bus, self.inj_bus)
        self._topo_keys = [-1]
        self._families = (_family(self._blocks_gen, by_dev=True), _family(self._blocks_exc),
                          _family(self._blocks_gov), _family(self._blocks_mot))

    def _system(self) -> kernel.System:
        """The kernel's description of the case, with one network per topology key."""
        zs = [self.net.z(k, self.fault_admittance) for k in self._topo_keys]
        # generator sources straight to port voltages: Zg = Z[:, inj] C_g diag(y_gen)
        zg = np.stack([(z @ self._cg) * self._ygen[:, 0] for z in zs])
        znn = np.stack([z[np.ix_(self._ports["nlport"], self._nl_inj)] for z in zs])
        zpn = np.stack([z[:, self._nl_inj] for z in zs])
        net = kernel.Network(np.ascontiguousarray(zg), np.ascontiguousarray(znn), np.ascontiguousarray(zpn),
                             **self._ports)
        return kernel.System(*self._families, self._efd0, self._pm0, net, self.dt, self.nl_iters,
                             float(self.case.base_mva))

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
        self._sys = self._system()
        code, k_on, k_off = (np.array(a, np.int64) for a in (codes, k_on, k_off))
        B, n_port, n_nl = self.B, len(self.port_bus), len(self._ports["nlport"])
        self.k = 0
        self._x = np.ascontiguousarray(np.repeat(self.x0.T, B, axis=0))
        self.online = np.ones((len(self.controlled), B))
        self.diverged = np.zeros(B, bool)
        self.diverged_at = np.full(B, np.nan)
        self._batch = kernel.Batch(
            x=self._x, d=np.ascontiguousarray(np.repeat(self._d0[None], B, axis=0)), v=np.zeros((B, n_port), complex),
            vnl=np.zeros((B, n_nl), complex), theta0=np.zeros((B, self.n_motor)),
            online=np.ones((B, len(self.controlled))), diverged=self.diverged, diverged_at=self.diverged_at,
            topo=np.where((k_on <= 0) & (0 < k_off), code, 0), k_on=k_on, k_off=k_off, code=code)
        self._work = kernel.work(self._sys, self.n_x)
        if not hasattr(self, "_kernels"):      # the argument types are the same at every reset
            s, b, w = self._sys, self._batch, self._work
            self._kernels = (kernel.entry(kernel.advance, s, b, 0, 0, self._record_buffers(0), w),
                             kernel.entry(kernel.initial_solve, s, b, 0, w),
                             kernel.entry(kernel.motor_power, s, b, w, np.zeros((self.B, self.n_motor), complex)))
        self._kernels[1](self._sys, self._batch, max(self.nl_iters, 8), self._work)
        self.init_mismatch = float(np.max(np.abs(self.v - self.pf.v[self.port_bus][:, None])))
        self._trace = [] if self._record else None
        return self.observation()

    @property
    def t(self) -> float:
        """Simulated time (s)."""
        return self.k * self.dt

    @property
    def x(self) -> np.ndarray:
        """The state (n_x, B), a view: writing it changes the simulation (:meth:`state_rows`)."""
        return self._x.T

    @property
    def v(self) -> np.ndarray:
        """Port voltages (n_port, B) complex at :attr:`t`, in :attr:`port_bus` order."""
        return self._batch.v.T

    def state_rows(self, model: str, state: str) -> np.ndarray:
        """Rows of :attr:`x` holding ``state`` of every device of ``model`` (e.g. "GENSAL", "eqp")."""
        blocks = [b for b in self._blocks_gen + self._blocks_exc + self._blocks_gov + self._blocks_mot
                  if b.model.NAME == model.upper()]
        if not blocks:
            raise KeyError(f"no {model} devices in this case")
        return np.concatenate([b.rows(b.model.STATES.index(state)) for b in blocks])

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
        self._batch.online[...] = self.online.T
        rec = self._record_buffers(n if self._trace is not None else 0)
        self._kernels[0](self._sys, self._batch, self.k, n, rec, self._work)
        if self._trace is not None and n:
            self._trace.append((self.t + self.dt * np.arange(1, n + 1), rec))
        self.k += n
        return self.observation()

    def observation(self) -> dict:
        """Observations, scenario-major: ``v`` (B, n_observe) |V| pu, ``load_fraction``
        (B, n_controlled), ``motor`` dict of (B, n_motor) arrays (discrete variables
        :data:`MOTOR_OBSERVED`, ``p_mw``), ``t``, ``diverged`` (B,)."""
        motor = {}
        if self.n_motor:
            d = self._batch.d
            disc = np.concatenate([d[:, sl][:, :, [getattr(b.model.DISC, key) for key in MOTOR_OBSERVED]]
                                   for b, sl in self._motor_slices], axis=1)      # (B, n_motor, 5), a copy
            motor = {key: disc[:, :, i] for i, key in enumerate(MOTOR_OBSERVED)}
            self._batch.online[...] = self.online.T
            s = np.zeros((self.B, self.n_motor), complex)
            self._kernels[2](self._sys, self._batch, self._work, s)
            motor["p_mw"] = s.real * self.case.base_mva
        return {"t": self.t, "v": np.abs(self._batch.v[:, self._oport]), "load_fraction": self.online.T.copy(),
                "motor": motor, "diverged": self.diverged.copy()}

    def trace(self) -> dict:
        """Recorded traces, time-major: ``t`` (n_steps,), ``v`` (n_steps, n_rec, B) complex
        bus voltages, ``omega`` / ``delta`` (n_steps, n_gen, B) speed (pu) and rotor angle
        (rad), ``pe`` (n_steps, n_gen, B) generator output P + jQ (pu system base),
        ``motor_p`` / ``motor_q`` (n_steps, n_motor, B) (MW, Mvar)."""
        if self._trace is None:
            raise RuntimeError("construct the Simulator with record=... to record traces")
        chunks = [r for _, r in self._trace]

        def cat(name):
            a = [getattr(r, name) for r in chunks]
            shape = (self.B, 0) + getattr(self._record_buffers(0), name).shape[2:]
            return np.concatenate(a, axis=1).transpose(1, 2, 0) if a else np.zeros(shape).transpose(1, 2, 0)

        motor = cat("motor")
        out = {"t": np.concatenate([t for t, _ in self._trace]) if self._trace else np.zeros(0),
               "v": cat("v"), "omega": cat("omega"), "delta": cat("delta"), "pe": cat("pe"),
               "motor_p": motor.real, "motor_q": motor.imag}
        out["buses"] = self.case.bus_numbers[self.record_buses]
        out["generators"] = self.gen_numbers
        out["motors"] = self.motor_numbers
        return out

    # ------------------------------------------------------------------------------------
    # internals
    # ------------------------------------------------------------------------------------

    def _record_buffers(self, n: int) -> kernel.Record:
        """Trace arrays for ``n`` steps (B, n, .)."""
        B, n_gen = self.B, len(self.gen_bus)
        return kernel.Record(self._rport, np.zeros((B, n, len(self._rport)), complex), np.zeros((B, n, n_gen)),
                             np.zeros((B, n, n_gen)), np.zeros((B, n, n_gen), complex),
                             np.zeros((B, n, self.n_motor), complex))

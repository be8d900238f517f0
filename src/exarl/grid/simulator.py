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

Operating points: a scenario may scale the loads, the A/C motors' share and the
generation (:mod:`exarl.grid.scenario`). Every distinct operating point of a batch gets
its own power flow, initial state, model coefficients, static load admittances and port
networks (per fault topology), set up at the first :meth:`reset` that needs it and kept
(:meth:`power_flow`). One kernel call still covers the whole batch: its System stacks the
batch's operating points and each scenario reads its own. The case's own operating point
is set up at construction and is the only one a batch of default scenarios touches (its
numbers are those of a simulator without operating points, bit for bit). :attr:`initial_load_pu` holds each scenario's initial load at
the controlled buses.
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

import dataclasses
import warnings
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from exarl.grid import kernel
from exarl.grid.case import Case
from exarl.grid.errors import CaseError, PowerFlowError
from exarl.grid.models import EXCITERS, GENERATORS, GOVERNORS, LOADS, kind
from exarl.grid.models.base import build_params
from exarl.grid.network import BOLTED_FAULT, PortNetwork
from exarl.grid.powerflow import PowerFlowResult, solve_power_flow
from exarl.grid.psse import MODEL_KIND
from exarl.grid.scenario import OperatingPoint, Scenario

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

    def fresh(self) -> _Block:
        """A copy with its own parameter arrays (``init`` writes derived ones into ``p``)."""
        return dataclasses.replace(self, p={k: np.array(v, copy=True) for k, v in self.p.items()})


@dataclass
class _Setup:
    """One operating point's set-up: its case and power flow, the models' parameters and
    initial states, the static load admittances and the port network, with the kernel's
    network matrices of the fault topologies seen so far (``topo_keys``: -1 = pre/post-fault,
    else a fault bus index)."""

    op: OperatingPoint
    case: Case
    pf: PowerFlowResult
    blocks_gen: list
    blocks_exc: list
    blocks_gov: list
    blocks_mot: list
    x0: np.ndarray = None
    """(n_x, 1) initial state."""
    d0: np.ndarray = None
    """(n_motor, n_d) initial motor discrete variables."""
    efd0: np.ndarray = None
    pm0: np.ndarray = None
    ygen: np.ndarray = None
    """(n_gen, 1) generator Norton admittances (pu system base)."""
    p_load0: np.ndarray = None
    """(n_bus,) initial load P per bus (pu system base)."""
    init_warnings: list = field(default_factory=list)
    ports: dict = None
    net: PortNetwork = None
    families: tuple = None
    topo_keys: list = field(default_factory=lambda: [-1])
    zcache: dict = field(default_factory=dict)
    """topology key -> (zg, znn, zpn) of the kernel's network."""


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
    pf : PowerFlowResult, optional
        The power flow of the case's own operating point (default: solved here). Other
        operating points (:class:`~exarl.grid.scenario.Scenario` load, motor-share and
        generation factors) are solved at their first :meth:`reset` with
        :func:`~exarl.grid.powerflow.solve_power_flow`'s defaults (:meth:`power_flow`).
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
        self._build_ports()
        self._ybus = case.ybus()
        self._setups: OrderedDict[OperatingPoint, _Setup] = OrderedDict()
        default = self._setup(OperatingPoint(), self.pf)
        self._default = default
        # the case's own operating point, as before operating points existed
        self.x0, self._d0, self._efd0, self._pm0 = default.x0, default.d0, default.efd0, default.pm0
        self._ygen, self.p_load0, self.net = default.ygen, default.p_load0, default.net
        self.init_warnings = default.init_warnings
        self.reset([Scenario()] * self.B)

    #: operating points kept set up (the case's own always; the least recently used go first)
    MAX_OPERATING_POINTS = 64

    # ------------------------------------------------------------------------------------
    # set-up
    # ------------------------------------------------------------------------------------

    def _build_blocks(self, overrides: dict) -> None:
        """Model blocks of the machines, their controls and the motors, with the dyr
        parameters (each operating point initialises its own copies); state rows."""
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

    def _operating_case(self, op: OperatingPoint) -> Case:
        """The case at operating point ``op`` (loads, generation; :meth:`Case.scaled`)."""
        if op.load_scale == 1.0 and op.gen_scale == 1.0 and op.load_offsets is None:
            return self.case
        buses = op.scaled_buses if op.load_scale != 1.0 else None
        try:
            return self.case.scaled(op.load_scale, buses, op.gen_scale, op.load_offsets)
        except (KeyError, ValueError) as e:
            raise ValueError(f"operating point {op.describe()}: {e.args[0]}") from None

    def _setup(self, op: OperatingPoint, pf: PowerFlowResult | None = None) -> _Setup:
        """Power flow, initial states, load admittances and port network of ``op``."""
        for b in op.scaled_buses or ():
            try:
                i = self.case.bus_index(b)
            except KeyError as e:
                raise ValueError(f"operating point {op.describe()}: {e.args[0]}") from None
            if not np.any((self.case.loads.bus == i) & self.case.loads.status):
                raise ValueError(f"operating point {op.describe()}: case '{self.case.name}': bus {b} has no "
                                 f"in-service load to scale")
        case = self._operating_case(op)
        if pf is None:
            try:
                pf = solve_power_flow(case)
            except PowerFlowError:
                try:
                    pf = solve_power_flow(case, flat_start=True)
                except PowerFlowError as e:
                    raise PowerFlowError(f"operating point {op.describe()}: {e} (also from a flat start)",
                                         max_mismatch=e.max_mismatch, bus=e.bus, iterations=e.iterations) from None
        st = _Setup(op, case, pf, [b.fresh() for b in self._blocks_gen], [b.fresh() for b in self._blocks_exc],
                    [b.fresh() for b in self._blocks_gov], [b.fresh() for b in self._blocks_mot])
        try:
            self._init_machines(st)
            ybus_load = self._init_loads(st)
        except CaseError as e:
            if op.is_default:
                raise
            raise CaseError(f"at operating point {op.describe()}: {e}") from None
        self._build_network(st, ybus_load)
        return st

    def _init_machines(self, st: _Setup) -> None:
        """Initial machine, exciter and governor states from the power flow; Norton admittances."""
        sb, v0, n_gen = st.case.base_mva, st.pf.v, len(self.gen_bus)
        s_gen = st.pf.s_gen[np.flatnonzero(st.case.generators.status)]
        st.x0 = np.zeros((self.n_x, 1))
        efd0, pm0 = np.full((n_gen, 1), np.nan), np.full((n_gen, 1), np.nan)
        st.ygen = np.zeros((n_gen, 1), complex)   # Norton admittance, system base
        for b in st.blocks_gen:
            if hasattr(b.model, "check"):
                bad = b.model.check(b.p)
                if bad:
                    raise CaseError("; ".join(f"{b.where[i]}: {m}" for i, m in bad), record=b.model.NAME)
            s = (s_gen[b.dev] * sb / self.mbase[b.dev])[:, None]
            xi, e0, p0 = b.model.init(b.p, v0[self.gen_bus[b.dev]][:, None], s)
            b.place(st.x0, xi)
            efd0[b.dev] = np.nan if e0 is None else e0
            pm0[b.dev] = p0
            st.ygen[b.dev] = b.model.admittance(b.p) * (self.mbase[b.dev] / sb)[:, None]
        vm0 = np.abs(v0)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            for b in st.blocks_exc:
                if np.any(np.isnan(efd0[b.dev])):
                    raise CaseError(f"{b.model.NAME} on a machine without field (GENCLS)", record=b.model.NAME)
                b.place(st.x0, b.model.init(b.p, efd0[b.dev], vm0[self.gen_bus[b.dev]][:, None], b.where))
            for b in st.blocks_gov:
                b.place(st.x0, b.model.init(b.p, pm0[b.dev], b.where))
        st.init_warnings = [str(w.message) for w in caught]
        st.efd0, st.pm0 = efd0[:, 0], pm0[:, 0]

    def _init_loads(self, st: _Setup) -> np.ndarray:
        """Initial motor states and discrete variables; returns the static load admittance
        per bus (n_bus,) complex (the motors' initial consumption taken out).

        ``motor_share_scale`` multiplies each motor's initial P (``motor_fraction`` times
        its load's P) at the scaled buses; the bus's load stays, so its static part takes
        the difference (it must keep P >= 0)."""
        case, ld, sb, op = st.case, st.case.loads, st.case.base_mva, st.op
        vm0 = np.abs(st.pf.v)
        vb = vm0[ld.bus]
        s_load = ((ld.p + 1j * ld.q) + (ld.ip + 1j * ld.iq) * vb + (ld.g - 1j * ld.b) * vb ** 2) * ld.status.astype(bool)
        s_static = s_load.copy()
        n_d = max([len(b.model.DISCRETE) for b in st.blocks_mot], default=0)
        st.d0 = np.zeros((self.n_motor, n_d))
        share = op.motor_share_scale
        scaled = (np.ones(len(ld), bool) if op.scaled_buses is None
                  else np.isin(ld.bus, [case.bus_index(b) for b in op.scaled_buses]))
        k = 0
        for b in st.blocks_mot:
            pmot = ld.motor_fraction[b.dev] * s_load[b.dev].real
            if share != 1.0:
                pmot = np.where(scaled[b.dev], pmot * share, pmot)
            q_m = pmot * np.tan(np.arccos(np.clip(b.p["CompPF"][:, 0], 1e-6, 1.0)))
            xi, d = b.model.init(b.p, (pmot + 0j)[:, None], vm0[ld.bus[b.dev]][:, None], sb, b.where)
            b.place(st.x0, xi)
            st.d0[k:k + b.n, :d.shape[1]] = d
            s_static[b.dev] -= pmot + 1j * q_m
            k += b.n
        nb = case.n_bus
        if share != 1.0:
            p_static = np.bincount(ld.bus, weights=s_static.real, minlength=nb)
            p_all = np.bincount(ld.bus, weights=s_load.real, minlength=nb)
            bad = np.flatnonzero(p_static < -1e-12 * np.maximum(np.abs(p_all), 1.0))
            if len(bad):
                b0 = bad[0]
                raise ValueError(
                    f"operating point {op.describe()}: the motors at bus {int(case.bus_numbers[b0])} would draw "
                    f"{(p_all[b0] - p_static[b0]) * sb:.1f} MW of the bus's {p_all[b0] * sb:.1f} MW load "
                    f"(Scenario.motor_share_scale too large)")
        ystatic = np.conj(s_static) / vm0[ld.bus] ** 2
        st.p_load0 = np.bincount(ld.bus, weights=s_load.real, minlength=nb)  # initial P per bus (pu)
        return (np.bincount(ld.bus, weights=ystatic.real, minlength=nb)
                + 1j * np.bincount(ld.bus, weights=ystatic.imag, minlength=nb))

    def _build_ports(self) -> None:
        """Ports (injections, observed and recorded buses); the same at every operating point."""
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
        self._port_index = dict(
            gport=np.array([pos[b] for b in self.gen_bus], np.int64),
            nlport=np.array([pos[b] for b in nl_bus], np.int64),
            mport=np.array([pos[b] for b in self.motor_bus], np.int64),
            m_nl=np.array([nlpos[b] for b in self.motor_bus], np.int64),
            ctrl_nl=np.array([nlpos[b] for b in self.controlled], np.int64))
        self._motor_ctrl = np.array([ctrl_index.get(b, -1) for b in self.motor_bus], np.int64)

    def _build_network(self, st: _Setup, ybus_load: np.ndarray) -> None:
        """The port-reduced network and the kernel's model families of an operating point."""
        st.ports = dict(**self._port_index,
                        ys_ctrl=np.ascontiguousarray(ybus_load[self.controlled], complex),
                        motor_ctrl=self._motor_ctrl, ygen=np.ascontiguousarray(st.ygen[:, 0]))
        y = self._ybus + np.diag(ybus_load)
        np.add.at(y, (self.gen_bus, self.gen_bus), st.ygen[:, 0])
        st.net = PortNetwork(y, self.port_bus, self.inj_bus)
        st.families = (_family(st.blocks_gen, by_dev=True), _family(st.blocks_exc),
                       _family(st.blocks_gov), _family(st.blocks_mot))

    def _z(self, st: _Setup, key: int) -> tuple:
        """``(zg, znn, zpn)`` of operating point ``st`` in topology ``key`` (memoised)."""
        if key not in st.zcache:
            z = st.net.z(key, self.fault_admittance)
            # generator sources straight to port voltages: Zg = Z[:, inj] C_g diag(y_gen)
            st.zcache[key] = ((z @ self._cg) * st.ygen[:, 0], z[np.ix_(st.ports["nlport"], self._nl_inj)],
                              z[:, self._nl_inj])
        return st.zcache[key]

    def _system(self, setups: Sequence[_Setup]) -> tuple[kernel.System, list[int]]:
        """The kernel's description of the operating points ``setups`` of a batch (their
        arrays stacked, in this order) with one network per (operating point, topology key);
        returns it and the first topology index of each operating point."""
        zs, first = [], []
        for st in setups:
            first.append(len(zs))
            zs.extend(self._z(st, k) for k in st.topo_keys)
        zg, znn, zpn = (np.ascontiguousarray(np.stack([z[i] for z in zs])) for i in range(3))

        def stack(arrays):
            return np.ascontiguousarray(np.stack(arrays))

        ports = dict(self._port_index, motor_ctrl=self._motor_ctrl,
                     ys_ctrl=stack([st.ports["ys_ctrl"] for st in setups]),
                     ygen=stack([st.ports["ygen"] for st in setups]))
        net = kernel.Network(zg, znn, zpn, **ports)
        fams = [kernel.Family(*setups[0].families[f][:4], stack([st.families[f].coef for st in setups]))
                for f in range(4)]
        sys_ = kernel.System(*fams, stack([st.efd0 for st in setups]), stack([st.pm0 for st in setups]), net,
                             self.dt, self.nl_iters, float(self.case.base_mva))
        return sys_, first

    def _operating_point(self, op: OperatingPoint) -> _Setup:
        """The set-up of ``op`` (cached; the least recently used beyond
        :attr:`MAX_OPERATING_POINTS` are dropped, never the case's own). Warns (once per
        set-up) with the models' initialisation notes (limits moved to the initial point,
        :attr:`init_warnings` of the case's own point)."""
        if op.is_default:
            return self._default
        st = self._setups.get(op)
        if st is None:
            st = self._setups[op] = self._setup(op)
            if st.init_warnings:
                warnings.warn(f"operating point {op.describe()}: initial state: " + "; ".join(st.init_warnings),
                              stacklevel=3)
            while len(self._setups) > self.MAX_OPERATING_POINTS:
                self._setups.popitem(last=False)
        else:
            self._setups.move_to_end(op)
        return st

    def power_flow(self, scenario: Scenario | OperatingPoint | None = None) -> PowerFlowResult:
        """The power flow of a scenario's operating point (None: the case's own, :attr:`pf`);
        solved and set up on first use."""
        if scenario is None:
            return self.pf
        op = scenario.operating_point if isinstance(scenario, Scenario) else scenario
        return self._operating_point(op).pf

    # ------------------------------------------------------------------------------------
    # public API
    # ------------------------------------------------------------------------------------

    def reset(self, scenarios: Sequence[Scenario]) -> dict:
        """Start ``B`` new episodes at t = 0, each from the power flow of its operating point
        (:attr:`Scenario.operating_point`); returns observations.

        Each distinct operating point of the batch has its own power flow, initial state,
        static load admittances, model coefficients and port networks (one per fault
        topology), set up on first use and kept (:meth:`power_flow`); the case's own
        operating point is set up once, at construction. Raises
        :class:`~exarl.grid.errors.PowerFlowError` naming the operating point when its
        power flow does not converge (from the case's solution nor from a flat start),
        :class:`ValueError` for a scaled bus the case does not have or a motor share above
        a bus's load.
        """
        scenarios = list(scenarios)
        if len(scenarios) != self.B:
            raise ValueError(f"reset needs {self.B} scenarios (the batch size), got {len(scenarios)}")
        groups: dict[OperatingPoint, list[int]] = {}
        setups: dict[OperatingPoint, _Setup] = {}
        for i, s in enumerate(scenarios):
            op = s.operating_point
            if op not in setups:
                try:
                    setups[op] = self._operating_point(op)
                except PowerFlowError as e:
                    raise PowerFlowError(f"scenario {i}: {e}", max_mismatch=e.max_mismatch, bus=e.bus,
                                         iterations=e.iterations) from None
                except CaseError as e:
                    raise CaseError(f"scenario {i}: {e}") from None
                except ValueError as e:
                    raise ValueError(f"scenario {i}: {e}") from None
            groups.setdefault(op, []).append(i)
        self.scenarios = scenarios
        codes, k_on, k_off = [], [], []
        for s in scenarios:
            keys = setups[s.operating_point].topo_keys
            if s.has_fault:
                fb = self.case.bus_index(int(s.fault_bus))
                if fb not in keys:
                    keys.append(fb)
                codes.append(keys.index(fb))
                k_on.append(int(round(s.fault_start / self.dt)))
                k_off.append(int(round(s.fault_end / self.dt)))
            else:
                codes.append(0)
                k_on.append(-1)
                k_off.append(-1)
        order = list(groups)
        self._sys, first = self._system([setups[op] for op in order])
        self._ops = order
        op_index = np.empty(self.B, np.int64)
        for j, op in enumerate(order):
            op_index[groups[op]] = j
        base = np.array(first, np.int64)[op_index]
        code = np.array(codes, np.int64) + base
        k_on, k_off = (np.array(a, np.int64) for a in (k_on, k_off))
        B, n_port, n_nl = self.B, len(self.port_bus), len(self._port_index["nlport"])
        self.k = 0
        if len(order) == 1:
            st = setups[order[0]]
            self._x = np.ascontiguousarray(np.repeat(st.x0.T, B, axis=0))
            d = np.ascontiguousarray(np.repeat(st.d0[None], B, axis=0))
        else:
            self._x = np.empty((B, self.n_x))
            d = np.empty((B,) + self._d0.shape)
            for op in order:
                self._x[groups[op]] = setups[op].x0[:, 0]
                d[groups[op]] = setups[op].d0
        self.online = np.ones((len(self.controlled), B))
        self.diverged = np.zeros(B, bool)
        self.diverged_at = np.full(B, np.nan)
        self._batch = kernel.Batch(
            x=self._x, d=d, v=np.zeros((B, n_port), complex),
            vnl=np.zeros((B, n_nl), complex), theta0=np.zeros((B, self.n_motor)),
            online=np.ones((B, len(self.controlled))), diverged=self.diverged, diverged_at=self.diverged_at,
            topo=np.where((k_on <= 0) & (0 < k_off), code, base), k_on=k_on, k_off=k_off, code=code, base=base,
            op=op_index)
        self._work = kernel.work(self._sys, self.n_x)
        if not hasattr(self, "_kernels"):      # the argument types are the same at every reset
            s, b, w = self._sys, self._batch, self._work
            self._kernels = (kernel.entry(kernel.advance, s, b, 0, 0, self._record_buffers(0), w),
                             kernel.entry(kernel.initial_solve, s, b, 0, w),
                             kernel.entry(kernel.motor_power, s, b, w, np.zeros((self.B, self.n_motor), complex)))
        self._kernels[1](self._sys, self._batch, max(self.nl_iters, 8), self._work)
        self._initial_load = np.empty((B, len(self.controlled)))
        mismatch = 0.0
        for op in order:
            st, idx = setups[op], groups[op]
            mismatch = max(mismatch, float(np.max(np.abs(self._batch.v[idx] - st.pf.v[self.port_bus]))))
            self._initial_load[idx] = st.p_load0[self.controlled]
        self.init_mismatch = mismatch
        self._trace = [] if self._record else None
        return self.observation()

    @property
    def initial_load_pu(self) -> np.ndarray:
        """Initial load P of the controlled buses, (B, n_controlled), pu on the system base
        (``case.base_mva``), for each scenario of the last :meth:`reset` at its operating
        point: every load of the bus (motor and static part) at the power-flow voltage --
        what :meth:`shed` fractions are fractions of. A copy."""
        return self._initial_load.copy()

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

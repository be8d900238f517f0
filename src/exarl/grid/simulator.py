"""Batched phasor-domain transient simulator (positive sequence, fixed step).

``B`` scenarios advance together. Each step is a modified-Euler (Heun) predictor-corrector
with the network solved at both stages, as in GridPACK's ``dsf`` (PSS/E-style
"alternating" solution)::

    V0 = net(x);   f0 = f(x, V0);   xp = x + dt f0
    V1 = net(xp);  f1 = f(xp, V1);  x  = x + dt/2 (f0 + f1)
    motor relays and timers updated with |V1|;  V1 is the reported voltage at t + dt

This class sets a case up in named steps -- the :class:`~exarl.grid.layout.Layout` of the
models' blocks in the state vector (:func:`~exarl.grid.layout.build_layout`, which reads and
freezes their parameters), the network's :class:`~exarl.grid.layout.Ports`, and one
:class:`~exarl.grid.operating.OperatingSetup` per operating point (power flow, the models'
initial states and derived values, port-reduced network per topology) -- and keeps the
batch's state; the stepping is the compiled :mod:`exarl.grid.kernel`, one call per
:meth:`advance` for the whole batch and segment.

Operating points: a scenario may scale the loads, the A/C motors' share and the
generation (:mod:`exarl.grid.scenario`). Every distinct operating point of a batch gets
its own power flow, initial state, model coefficients, static load admittances and port
networks (per fault topology), set up at the first :meth:`reset` that needs it and kept
(:meth:`power_flow`). One kernel call still covers the whole batch: its System stacks the
batch's operating points and each scenario reads its own. The case's own operating point
is set up at construction and is the only one a batch of default scenarios touches (its
numbers are those of a simulator without operating points, bit for bit).
:attr:`initial_load_pu` holds each scenario's initial load at the controlled buses. The
state of device ``j`` of a model occupies ``len(STATES)`` consecutive rows of ``x`` (n_x, B)
(:attr:`layout`, :meth:`state_rows`).

Events act between steps: a bolted fault at ``fault_start`` switches the topology for
the steps that start in ``[fault_start, fault_start + duration)``; ``shed`` scales the
controlled loads before the next step. A scenario whose state turns non-finite or whose
voltage exceeds 5 pu is flagged in ``diverged`` and frozen; the others go on.

>>> from exarl.grid.case_json import load_case
>>> sim = Simulator(load_case("ieee39_gridpack"), batch=2)          # doctest: +SKIP
>>> obs = sim.reset([Scenario(4, 1.0, 0.08), Scenario()])          # doctest: +SKIP
>>> obs = sim.advance(2.0); obs["v"].shape                          # doctest: +SKIP
(2, 4)
"""

from __future__ import annotations

import warnings
from collections import OrderedDict
from collections.abc import Mapping, Sequence

import numpy as np

from exarl.grid import kernel
from exarl.grid.case import Case
from exarl.grid.composite_load import composite_parts_bus
from exarl.grid.errors import GridError
from exarl.grid.layout import build_layout, build_ports
from exarl.grid.network import BOLTED_FAULT
from exarl.grid.operating import OperatingSetup, set_up
from exarl.grid.powerflow import PowerFlowResult, solve_power_flow
from exarl.grid.scenario import OperatingPoint, Scenario

__all__ = ["Simulator", "Scenario"]

#: motor observations (discrete variables) reported by :meth:`Simulator.observation`
MOTOR_OBSERVED = ("runA", "runB", "fthA", "fthB", "kcon")


class Simulator:
    """Batched transient simulation of a case with a fixed step.

    Parameters
    ----------
    case : Case
        Network, loads, generators and dynamic records (:func:`exarl.grid.case_json.load_case`).
    batch : int
        Number of scenarios ``B``.
    dt : float
        Integration step (s).
    observe : sequence of int
        Bus numbers whose ``|V|`` goes into the observations.
    controlled : sequence of int
        Bus numbers whose loads :meth:`shed` acts on (motor and static part alike; at a bus
        whose load is a composite load, its parts at the composite's load bus).
    record : bool or sequence of int or "all"
        Record traces each step: ``True`` records the observed buses, a list those buses,
        ``"all"`` every bus; see :meth:`trace`.
    overrides : mapping, optional
        ``{model: {param: value}}`` replacing dyr values for every device of the model.
    nl_iters : int
        Most Newton updates of the motor/shed-load solution per network solve (it stops
        when its residual is at most :data:`~exarl.grid.kernel.NL_TOL`; see
        :attr:`network_residual`).
    pf : PowerFlowResult, optional
        The power flow of the case's own operating point (default: solved here). Other
        operating points (:class:`~exarl.grid.scenario.Scenario` load, motor-share and
        generation factors) are solved at their first :meth:`reset` with
        :func:`~exarl.grid.powerflow.solve_power_flow`'s defaults (:meth:`power_flow`).
    fault_admittance : complex
        Shunt admittance of a bus fault, pu system base (default bolted, ``-j 1e9``;
        ``1 / (rf + j xf)`` reproduces ANDES's ``Fault``).

    Raises
    ------
    CaseLookupError
        An observed, controlled or recorded bus the case does not have.
    CaseError
        Dynamic data the simulator cannot set up (:func:`~exarl.grid.layout.build_layout`).
    PowerFlowError
        The case's own power flow does not converge.
    """

    #: operating points kept set up (the case's own always; the least recently used go first)
    MAX_OPERATING_POINTS = 64

    def __init__(self, case: Case, batch: int = 1, dt: float = 0.005, *,
                 observe: Sequence[int] = (504, 507, 508, 518),
                 controlled: Sequence[int] = (504, 507, 518),
                 record: bool | Sequence[int] | str = False,
                 overrides: Mapping[str, Mapping[str, float]] | None = None,
                 nl_iters: int = 20, pf=None, fault_admittance: complex = BOLTED_FAULT):
        if batch < 1:
            raise ValueError(f"batch must be >= 1, got {batch}")
        if isinstance(nl_iters, bool) or not (isinstance(nl_iters, int | np.integer) and nl_iters >= 1):
            raise ValueError(f"nl_iters must be an integer >= 1 (Newton updates per network solve), got {nl_iters!r}")
        self.case, self.B, self.dt, self.nl_iters = case, int(batch), float(dt), int(nl_iters)
        self.fault_admittance = complex(fault_admittance)
        self.pf = pf if pf is not None else solve_power_flow(case)
        self._set_buses(observe, controlled, record)
        self._set_layout(overrides)
        self.ports = build_ports(self.gen_bus, self.motor_bus, self.controlled, self.observe, self.record_buses)
        self.port_bus = self.ports.port_bus
        self._ybus = case.ybus()
        self._setups: OrderedDict[OperatingPoint, OperatingSetup] = OrderedDict()
        self._set_default(self._set_up(OperatingPoint(), self.pf))
        self.reset([Scenario()] * self.B)

    # ------------------------------------------------------------------------------------
    # set-up
    # ------------------------------------------------------------------------------------

    def _set_buses(self, observe, controlled, record) -> None:
        """Bus indices of the observed, controlled and recorded buses."""
        case = self.case
        self.observe = np.array([case.bus_index(b) for b in observe], int)
        self.controlled = np.array([case.bus_index(b) for b in composite_parts_bus(case, controlled)], int)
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

    def _set_layout(self, overrides) -> None:
        """The models' blocks (parameters read and frozen) and the simulated generators and
        motors."""
        case = self.case
        self.layout = build_layout(case, overrides)
        self.gen_bus, self.mbase = self.layout.gen_bus, self.layout.mbase
        self.gen_ids = case.generators.id[self.layout.gen]
        self.gen_numbers = case.bus_numbers[self.gen_bus]
        self.motor_bus = case.loads.bus[self.layout.motor_load]
        self.motor_numbers = case.bus_numbers[self.motor_bus]
        self.n_motor = len(self.motor_bus)
        # each A/C motor block's slice of the motor axis and the columns of MOTOR_OBSERVED in its discrete
        # variables (the other dynamic loads, the composite loads' parts, have none of them: NaN)
        self._motor_observed = [(sl, [getattr(b.model.DISC, key) for key in MOTOR_OBSERVED])
                                for b, sl in self.layout.motor_slices() if set(MOTOR_OBSERVED) <= set(b.model.DISCRETE)]
        self.n_x = self.layout.n_x

    def _set_default(self, default: OperatingSetup) -> None:
        """The case's own operating point, as before operating points existed."""
        self._default = default
        self.x0, self._d0, self.p_load0 = default.x0, default.d0, default.p_load0
        self.init_warnings = default.init_warnings

    def _set_up(self, op: OperatingPoint, pf: PowerFlowResult | None = None) -> OperatingSetup:
        """Power flow, initial states, load admittances and port network of ``op``
        (:func:`exarl.grid.operating.set_up`)."""
        return set_up(self.case, self.layout, self.ports, self.controlled, self._ybus, op, pf)

    def _z(self, st: OperatingSetup, key: int) -> tuple:
        """``(zg, znn, zpn)`` of operating point ``st`` in topology ``key`` (memoised)."""
        if key not in st.zcache:
            z = st.net.z(key, self.fault_admittance)
            # generator sources straight to port voltages: Zg = Z[:, inj] C_g diag(y_gen)
            nl_inj = self.ports.nl_inj
            st.zcache[key] = ((z @ self.ports.cg) * st.ygen[:, 0], z[np.ix_(st.ports["nlport"], nl_inj)],
                              z[:, nl_inj])
        return st.zcache[key]

    def _system(self, setups: Sequence[OperatingSetup]) -> tuple[kernel.System, list[int]]:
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

        ports = dict(self.ports.index, motor_ctrl=self.ports.motor_ctrl,
                     ys_ctrl=stack([st.ports["ys_ctrl"] for st in setups]),
                     ygen=stack([st.ports["ygen"] for st in setups]),
                     ymach=stack([st.ports["ygen"] * (self.case.base_mva / self.mbase) for st in setups]))
        net = kernel.Network(zg, znn, zpn, **ports)
        fams = [kernel.Family(*setups[0].families[f][:4], stack([st.families[f].coef for st in setups]))
                for f in range(len(setups[0].families))]
        sys_ = kernel.System(*fams, stack([st.efd0 for st in setups]), stack([st.pm0 for st in setups]), net,
                             self.dt, self.nl_iters, float(self.case.base_mva))
        return sys_, first

    def _operating_point(self, op: OperatingPoint) -> OperatingSetup:
        """The set-up of ``op`` (cached; the least recently used beyond
        :attr:`MAX_OPERATING_POINTS` are dropped, never the case's own). Warns (once per
        set-up) with the models' initialisation notes (limits moved to the initial point,
        :attr:`init_warnings` of the case's own point)."""
        if op.is_default:
            return self._default
        st = self._setups.get(op)
        if st is None:
            st = self._setups[op] = self._set_up(op)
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
        :class:`~exarl.grid.errors.ScenarioError` (a ``ValueError``) for a scaled bus the
        case does not have or a motor share above a bus's load, and
        :class:`~exarl.grid.errors.CaseLookupError` for a fault bus the case does not have;
        each message starts with the scenario's position.
        """
        scenarios = list(scenarios)
        if len(scenarios) != self.B:
            raise ValueError(f"reset needs {self.B} scenarios (the batch size), got {len(scenarios)}")
        order, groups, setups = self._batch_setups(scenarios)
        self.scenarios = scenarios
        codes, k_on, k_off = self._fault_steps(scenarios, setups)
        self._sys, first = self._system([setups[op] for op in order])
        op_index = np.empty(self.B, np.int64)
        for j, op in enumerate(order):
            op_index[groups[op]] = j
        base = np.array(first, np.int64)[op_index]
        code = codes + base
        self.k = 0
        self._x, d = self._initial_state(order, groups, setups)
        self.online = np.ones((len(self.controlled), self.B))
        self.diverged = np.zeros(self.B, bool)
        self.diverged_at = np.full(self.B, np.nan)
        B, n_port, n_nl = self.B, len(self.port_bus), len(self.ports.index["nlport"])
        self._batch = kernel.Batch(
            x=self._x, d=d, v=np.zeros((B, n_port), complex),
            vnl=np.zeros((B, n_nl), complex), theta0=np.zeros((B, self.n_motor)),
            online=np.ones((B, len(self.controlled))), diverged=self.diverged, diverged_at=self.diverged_at,
            topo=np.where((k_on <= 0) & (0 < k_off), code, base), k_on=k_on, k_off=k_off, code=code, base=base,
            op=op_index, jac=np.zeros((B, 2 * n_nl, 2 * n_nl)), piv=np.zeros((B, 2 * n_nl), np.int64),
            tref=np.full(B, -1, np.int64), nlcount=np.zeros((B, 2), np.int64), nlres=np.zeros(B))
        self._work = kernel.work(self._sys, self.n_x)
        self._compile_kernels()
        self._kernels[1](self._sys, self._batch, self.nl_iters, self._work)
        self._initial_load, self.init_mismatch = self._initial_load_and_mismatch(order, groups, setups)
        self._trace = [] if self._record else None
        return self.observation()

    def _batch_setups(self, scenarios: list[Scenario]) -> tuple[list, dict, dict]:
        """The batch's distinct operating points in order of appearance, the scenarios of
        each and their set-ups (an error names the first scenario of its operating point)."""
        groups: dict[OperatingPoint, list[int]] = {}
        setups: dict[OperatingPoint, OperatingSetup] = {}
        for i, s in enumerate(scenarios):
            op = s.operating_point
            if op not in setups:
                try:
                    setups[op] = self._operating_point(op)
                except GridError as e:
                    raise e.prefixed(f"scenario {i}") from None
            groups.setdefault(op, []).append(i)
        return list(groups), groups, setups

    def _fault_steps(self, scenarios: list[Scenario], setups: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per scenario (B,): the topology while faulted (a position among its operating
        point's ``topo_keys``, the fault bus added if new) and the first and last-plus-one
        faulted step (-1: no fault)."""
        codes, k_on, k_off = [], [], []
        for i, s in enumerate(scenarios):
            keys = setups[s.operating_point].topo_keys
            if s.has_fault:
                try:
                    fb = self.case.bus_index(int(s.fault_bus))
                except GridError as e:
                    raise e.prefixed(f"scenario {i}") from None
                if fb not in keys:
                    keys.append(fb)
                codes.append(keys.index(fb))
                k_on.append(int(round(s.fault_start / self.dt)))
                k_off.append(int(round(s.fault_end / self.dt)))
            else:
                codes.append(0)
                k_on.append(-1)
                k_off.append(-1)
        return tuple(np.array(a, np.int64) for a in (codes, k_on, k_off))

    def _initial_state(self, order, groups, setups) -> tuple[np.ndarray, np.ndarray]:
        """``x`` (B, n_x) and the motors' discrete variables (B, n_motor, n_d) of each
        scenario's operating point."""
        if len(order) == 1:
            st = setups[order[0]]
            x = np.ascontiguousarray(np.repeat(st.x0.T, self.B, axis=0))
            d = np.ascontiguousarray(np.repeat(st.d0[None], self.B, axis=0))
            return x, d
        x = np.empty((self.B, self.n_x))
        d = np.empty((self.B,) + self._d0.shape)
        for op in order:
            x[groups[op]] = setups[op].x0[:, 0]
            d[groups[op]] = setups[op].d0
        return x, d

    def _compile_kernels(self) -> None:
        """The kernel's entry points for this simulator's argument types (the same at every
        reset; loaded from numba's cache or compiled at the first)."""
        if not hasattr(self, "_kernels"):
            s, b, w = self._sys, self._batch, self._work
            advance, initial_solve, motor_power = kernel.entry_points_for(b.spec.name for b in self.layout.blocks())
            self._kernels = (kernel.entry(advance, s, b, 0, 0, self._record_buffers(0), w),
                             kernel.entry(initial_solve, s, b, 0, w),
                             kernel.entry(motor_power, s, b, w, np.zeros((self.B, self.n_motor), complex)))

    def _initial_load_and_mismatch(self, order, groups, setups) -> tuple[np.ndarray, float]:
        """Each scenario's initial load at the controlled buses (B, n_ctrl) and the largest
        difference between the initial port voltages and the power flow's."""
        load = np.empty((self.B, len(self.controlled)))
        mismatch = 0.0
        for op in order:
            st, idx = setups[op], groups[op]
            mismatch = max(mismatch, float(np.max(np.abs(self._batch.v[idx] - st.pf.v[self.port_bus]))))
            load[idx] = st.p_load0[self.controlled]
        return load, mismatch

    @property
    def initial_load_pu(self) -> np.ndarray:
        """Initial load P of the controlled buses, (B, n_controlled), pu on the system base
        (``case.base_mva``), for each scenario of the last :meth:`reset` at its operating
        point: every load of the bus (motor and static part) at the power-flow voltage --
        what :meth:`shed` fractions are fractions of. A copy."""
        return self._initial_load.copy()

    @property
    def network_residual(self) -> np.ndarray:
        """(B,) the largest residual (pu) a motor/shed-load solution has left since
        :meth:`reset`: at most :data:`~exarl.grid.kernel.NL_TOL` when every network solution
        converged within ``nl_iters`` Newton updates."""
        return self._batch.nlres.copy()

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
        """Rows of :attr:`x` holding ``state`` of every device of ``model`` (e.g. "GENSAL", "eqp");
        :class:`~exarl.grid.errors.CaseLookupError` (a ``KeyError``) if the case has none."""
        return self.layout.rows(model, state)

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
        :data:`MOTOR_OBSERVED` of the A/C motors, NaN for other dynamic loads, ``p_mw``), ``t``,
        ``diverged`` (B,)."""
        motor = {}
        if self.n_motor:
            d = self._batch.d
            disc = np.full((self.B, self.n_motor, len(MOTOR_OBSERVED)), np.nan)
            for sl, cols in self._motor_observed:
                disc[:, sl] = d[:, sl][:, :, cols]
            motor = {key: disc[:, :, i] for i, key in enumerate(MOTOR_OBSERVED)}
            self._batch.online[...] = self.online.T
            s = np.zeros((self.B, self.n_motor), complex)
            self._kernels[2](self._sys, self._batch, self._work, s)
            motor["p_mw"] = s.real * self.case.base_mva
        return {"t": self.t, "v": np.abs(self._batch.v[:, self.ports.observed]), "load_fraction": self.online.T.copy(),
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
        out["generator_ids"] = self.gen_ids
        out["motors"] = self.motor_numbers
        return out

    # ------------------------------------------------------------------------------------
    # internals
    # ------------------------------------------------------------------------------------

    def _record_buffers(self, n: int) -> kernel.Record:
        """Trace arrays for ``n`` steps (B, n, .)."""
        B, n_gen = self.B, len(self.gen_bus)
        rport = self.ports.recorded
        return kernel.Record(rport, np.zeros((B, n, len(rport)), complex), np.zeros((B, n, n_gen)),
                             np.zeros((B, n, n_gen)), np.zeros((B, n, n_gen), complex),
                             np.zeros((B, n, self.n_motor), complex))

"""ACMTBLU1: WECC single-phase air-conditioner motor ("ld1pac", motor D of CMLD).

A static performance model of an aggregate of compressor motors, split into a part A
(fraction ``1 - Frst``, never restarts) and a part B (fraction ``Frst``, restarts).
Per unit on the motor MVA base ``MVA = P_motor / CompLF``, with the initial consumption
``P = CompLF``, ``Q = P tan(acos CompPF)`` at the initial voltage V0. A *running* unit
draws (``df`` = measured frequency - 1)::

    V >= Vbrk:          P = (P0 + Kp1 (V - Vbrk)^Np1) (1 + CmpKpf df),  Q = (Q0 + Kq1 (V - Vbrk)^Nq1) (1 + CmpKqf df)
    Vstall <= V < Vbrk: P = (P0 + Kp2 (Vbrk - V)^Np2) (1 + CmpKpf df),  Q = (Q0 + Kq2 (Vbrk - V)^Nq2) (1 + CmpKqf df)

with P0, Q0 chosen so that the curve passes through the initial point; a *stalled* unit
is the impedance ``Rstall + j Xstall``. Below Vstall the running curves are not defined
(P grows without bound as V -> 0), so a running unit is represented by its stall
impedance there as well (GridPACK does the same below its ``Vstallbrk``).

Protection and logic, per the WECC composite load model specification:

* stall: a running part whose terminal voltage stays below Vstall for Tstall stalls;
* restart: a stalled part B whose voltage stays above Vrst for Trst runs again;
* thermal relay: ``d theta/dt = (I^2 Rstall - theta) / Tth`` per part; between Th1t and
  Th2t a linear fraction of the part is tripped (the tripped fraction only grows);
* contactor: with the measured voltage ``vm`` (lag Tv) below Vc1off a linear fraction
  (all below Vc2off) drops out; above Vc2on a linear fraction of what dropped out
  reconnects, all of it above Vc1on;
* undervoltage relay: ``vm`` below Uvtr1 for Ttr1 (or Uvtr2 for Ttr2) trips ``Fuvr``.

Thermal input -- a deliberate choice: ``I`` is the unit's *actual* current at the
present terminal voltage, ``|S(V)| / V`` with the same branch (running curve or stall
impedance) used for the network injection. It is bounded (it tends to 0 with V through
the stall impedance), so a bolted fault at the motor bus does not heat the motor.
GridPACK's ``acmotor.cpp`` divides the previous step's power by the present voltage
(``(P - jQ)/V`` with V ~ 1e-11) and trips part A thermally during such a fault; it also
assigns part B's running current to part A's variable, so a running part B never heats.
Neither defect is reproduced here. Nq1/Nq2 are read from their own dyr fields (GridPACK's
parser takes them from Kq1/Kq2).
Reference: WECC MVWG, "WECC Composite Load Model Specification" (2015), motor D.
"""

from __future__ import annotations

import numpy as np

from exarl.grid.errors import CaseError
from exarl.grid.models.base import LoadInit, Param, Values, clip, coefficients, jit, magnitude, packer, power

NAME = "ACMTBLU1"
KIND = "load"
#: written in a dyr file as a PSS/E user model: ``IBUS 'USRLOD' LID 'ACMTBLU1' <7 integers> CONs /``
USRLOD = True
STATES = ("vm", "fm", "thA", "thB")
#: discrete (event-driven) per-device, per-scenario variables, all float arrays (n, B)
DISCRETE = ("runA", "runB", "tstA", "tstB", "trst", "fthA", "fthB", "kcon", "kmin", "kuv", "tuv1", "tuv2", "low")

PARAMS = (
    Param("Tstall", 0.033, "s", "stall delay", "nonnegative"),
    Param("Trestart", 0.4, "s", "restart delay", "nonnegative"),
    Param("Tv", 0.02, "s", "voltage measurement lag (contactor, UV relay)", "positive"),
    Param("Tf", 0.05, "s", "frequency measurement lag", "positive"),
    Param("CompLF", 1.0, "pu", "compressor load factor (0 means 1)", "nonnegative"),
    Param("CompPF", 0.97, "pu", "compressor power factor", "positive"),
    Param("Vstall", 0.6, "pu", "stall voltage", "positive"),
    Param("Rstall", 0.124, "pu", "stalled resistance (motor base)", "positive"),
    Param("Xstall", 0.114, "pu", "stalled reactance (motor base)", "nonnegative"),
    Param("LFadj", 0.0, "pu", "load-factor adjustment of Vstall and Vbrk"),
    Param("Kp1", 0.0, "pu", "P coefficient above Vbrk"),
    Param("Np1", 1.0, "-", "P exponent above Vbrk"),
    Param("Kq1", 6.0, "pu", "Q coefficient above Vbrk"),
    Param("Nq1", 2.0, "-", "Q exponent above Vbrk"),
    Param("Kp2", 12.0, "pu", "P coefficient below Vbrk"),
    Param("Np2", 3.2, "-", "P exponent below Vbrk"),
    Param("Kq2", 11.0, "pu", "Q coefficient below Vbrk"),
    Param("Nq2", 2.5, "-", "Q exponent below Vbrk"),
    Param("Vbrk", 0.86, "pu", "break-down voltage of the running curves", "positive"),
    Param("Frst", 0.2, "pu", "fraction that can restart (part B)", "fraction"),
    Param("Vrst", 0.95, "pu", "restart voltage", "positive"),
    Param("CmpKpf", 1.0, "pu/pu", "frequency sensitivity of running P"),
    Param("CmpKqf", -3.3, "pu/pu", "frequency sensitivity of running Q"),
    Param("Vc1off", 0.5, "pu", "contactor: voltage where dropping out begins", "nonnegative"),
    Param("Vc2off", 0.4, "pu", "contactor: voltage where all has dropped out", "nonnegative"),
    Param("Vc1on", 0.6, "pu", "contactor: voltage where all has reconnected", "nonnegative"),
    Param("Vc2on", 0.5, "pu", "contactor: voltage where reconnecting begins", "nonnegative"),
    Param("Tth", 10.0, "s", "thermal time constant", "positive"),
    Param("Th1t", 0.7, "pu", "thermal trip start", "nonnegative"),
    Param("Th2t", 1.9, "pu", "thermal trip complete", "nonnegative"),
    Param("Fuvr", 0.0, "pu", "fraction with undervoltage relay", "fraction"),
    Param("UVtr1", 0.6, "pu", "UV relay first pick-up voltage", "nonnegative"),
    Param("Ttr1", 0.02, "s", "UV relay first delay", "nonnegative"),
    Param("UVtr2", 0.0, "pu", "UV relay second pick-up voltage", "nonnegative"),
    Param("Ttr2", 9999.0, "s", "UV relay second delay", "nonnegative"),
)


#: positions of the discrete variables in a device's row
DISC = coefficients(*DISCRETE)
COEFS = coefficients("Tstall", "Trestart", "Tv", "Tf", "Rstall", "Kp1", "Np1", "Kq1", "Nq1", "Kp2", "Np2", "Kq2",
                     "Nq2", "Frst", "Vrst", "CmpKpf", "CmpKqf", "Vc1off", "Vc2off", "Vc1on", "Vc2on", "Tth", "Th1t",
                     "Th2t", "Fuvr", "UVtr1", "Ttr1", "UVtr2", "Ttr2", "Vstall_a", "Vbrk_a", "P0", "Q0", "mscale",
                     "ystall_r", "ystall_i", "ystall2")


@jit
def running_curve(v, vbrk, kp1, np1, kq1, nq1, kp2, np2, kq2, nq2):
    """Voltage terms ``(dP, dQ)`` of the running curves without P0/Q0 at voltage ``v`` (pu):
    the ``*2`` terms below Vbrk, the ``*1`` terms at or above it."""
    if v < vbrk:
        dn = vbrk - v
        return kp2 * power(dn, np2), kq2 * power(dn, nq2)
    up = v - vbrk
    dp = kp1 * power(up, np1) if kp1 != 0 else 0.0
    dq = kq1 * power(up, nq1) if kq1 != 0 else 0.0
    return dp, dq


def init(p, s0, v0, base_mva, where) -> LoadInit:
    """States, discrete variables and derived values from the motor's initial consumption.

    Parameters
    ----------
    s0 : complex (n, 1), motor P + jQ at t = 0 (pu system base); only P is used, Q follows
        from CompPF (the caller makes the static remainder absorb the difference).
    v0 : complex (n, 1), initial voltage (pu).
    base_mva : float, system base (MVA).

    Returns
    -------
    LoadInit
        ``x`` (4, n, 1); ``disc`` (n, len(DISCRETE)) the discrete variables; ``s`` the initial
        consumption ``P + j P tan(acos CompPF)`` (pu system base); ``derived``: the
        load factor in effect ``load_factor`` (CompLF, 0 meaning 1), the stall and break-down
        voltages ``Vstall_a``, ``Vbrk_a`` after LFadj, the motor base ``MVA`` and its ratio
        ``mscale`` to the system base, the running curves' constants ``P0``, ``Q0`` and the
        stall admittance ``ystall_r + j ystall_i`` (``ystall2`` its squared magnitude).
    """
    v0 = np.abs(v0)
    lf = np.where(p["CompLF"] > 0, p["CompLF"], 1.0)
    d = dict(load_factor=lf, Vstall_a=p["Vstall"] * (1.0 + p["LFadj"] * (lf - 1.0)),
             Vbrk_a=p["Vbrk"] * (1.0 + p["LFadj"] * (lf - 1.0)))
    pmw = s0.real * base_mva
    d["MVA"] = pmw / lf
    d["mscale"] = d["MVA"] / base_mva
    pinit = lf
    qinit = lf * np.tan(np.arccos(np.clip(p["CompPF"], 1e-6, 1.0)))
    curve = [d["Vbrk_a"], *(p[k] for k in ("Kp1", "Np1", "Kq1", "Nq1", "Kp2", "Np2", "Kq2", "Nq2"))]
    curve = np.array([running_curve.py_func(float(v0[i, 0]), *(float(a[i, 0]) for a in curve))
                      for i in range(v0.shape[0])]).reshape(-1, 2)
    d["P0"] = pinit - curve[:, :1]
    d["Q0"] = qinit - curve[:, 1:]
    ystall = 1.0 / (p["Rstall"] + 1j * p["Xstall"])
    d["ystall_r"], d["ystall_i"] = ystall.real, ystall.imag
    d["ystall2"] = np.abs(ystall) ** 2
    _check_initial_point(p, d, pmw, v0, where)
    disc = np.zeros((v0.shape[0], len(DISCRETE)))
    disc[:, [DISC.runA, DISC.runB, DISC.fthA, DISC.fthB, DISC.kcon, DISC.kmin, DISC.kuv]] = 1.0
    i0 = np.hypot(pinit, qinit) / v0
    th0 = i0 ** 2 * p["Rstall"]
    s = s0.real * (1.0 + 1j * np.tan(np.arccos(np.clip(p["CompPF"], 1e-6, 1.0))))
    return LoadInit(np.stack([v0, np.ones_like(v0), th0, th0]), disc, Values(d), s + 0j)


def _check_initial_point(p, d, pmw, v0, where) -> None:
    """:class:`CaseError` listing every motor with no power, an initial voltage below its
    stall voltage or inconsistent contactor voltages."""
    problems = []
    for i in range(v0.shape[0]):
        if pmw[i, 0] <= 0:
            problems.append(f"{where[i]}: motor power {pmw[i, 0]:g} MW must be > 0")
        if v0[i, 0] < d["Vstall_a"][i, 0]:
            problems.append(f"{where[i]}: initial voltage {v0[i, 0]:.3f} below Vstall {d['Vstall_a'][i, 0]:.3f}")
        if p["Vc2off"][i, 0] > p["Vc1off"][i, 0] or p["Vc2on"][i, 0] > p["Vc1on"][i, 0]:
            problems.append(f"{where[i]}: need Vc2off <= Vc1off and Vc2on <= Vc1on")
    if problems:
        raise CaseError("; ".join(problems), record=NAME)


pack = packer(COEFS)


@jit
def voltage_terms(c, v, d):
    """The parts of the running admittance that depend on the voltage ``v`` (pu) alone:
    ``(P0 + dP(v'), Q0 + dQ(v'), v'^2)`` with ``v' = max(v, Vstall)``; see
    :func:`running_admittance`. With both parts stalled (discrete state ``d``) or the step
    begun below Vstall (``low``) no unit is on its running curve and the terms are not used:
    then ``(0, 0, 1)``, without the curve's powers."""
    if (d[DISC.runA] < 0.5 and d[DISC.runB] < 0.5) or d[DISC.low] > 0.5:
        return 0.0, 0.0, 1.0
    v = np.maximum(v, c[COEFS.Vstall_a])
    dp, dq = running_curve(v, c[COEFS.Vbrk_a], c[COEFS.Kp1], c[COEFS.Np1], c[COEFS.Kq1], c[COEFS.Nq1],
                           c[COEFS.Kp2], c[COEFS.Np2], c[COEFS.Kq2], c[COEFS.Nq2])
    return c[COEFS.P0] + dp, c[COEFS.Q0] + dq, v * v


@jit
def running_admittance(c, vt, fm):
    """Admittance (complex, motor base) of one *running* unit on its running curve, from the
    :func:`voltage_terms` ``vt`` of its voltage and the measured frequency ``fm`` (pu)."""
    pv, qv, vs = vt
    df = fm - 1.0
    pr = pv * (1.0 + c[COEFS.CmpKpf] * df)
    qr = qv * (1.0 + c[COEFS.CmpKqf] * df)
    return complex(pr / vs, -(qr / vs))


@jit
def weights(c, d, fonline):
    """The factors of the motor admittance that change only with the discrete state ``d``
    (len(DISCRETE),) and the fraction ``fonline`` not shed: ``(s_run, s_tot)``, system base
    per unit admittance. ``s_tot`` weighs every connected unit, ``s_run`` those on their
    running curve: running, in a step begun at or above Vstall."""
    scale = c[COEFS.mscale] * fonline * d[DISC.kuv] * d[DISC.kcon]
    wa = (1.0 - c[COEFS.Frst]) * d[DISC.fthA]
    wb = c[COEFS.Frst] * d[DISC.fthB]
    s_run = scale * (wa * (d[DISC.runA] > 0.5) + wb * (d[DISC.runB] > 0.5)) * (d[DISC.low] < 0.5)
    return s_run, scale * (wa + wb)


@jit
def admittance(c, w, v, x, vt):
    """Equivalent admittance (complex, pu system base) of the motor at voltage ``v`` (pu) from
    its :func:`weights` ``w``, states ``x`` (the measured frequency) and :func:`voltage_terms`
    ``vt``: units on the running curve (``w``'s ``s_run``) that admittance, the others the
    stall impedance. Injection ``-Y V``."""
    s_run, s_tot = w
    return s_run * running_admittance(c, vt, x[1]) + (s_tot - s_run) * complex(c[COEFS.ystall_r], c[COEFS.ystall_i])


@jit
def source(c, x, w):
    """No internal voltage: the motor is an admittance only (Norton source 0)."""
    return 0j


@jit
def frequency(c, x):
    """The measured frequency (pu), state ``fm``."""
    return x[1]


@jit
def derivatives(c, x, d, vc, fbus, dx, vt):
    """Fill ``dx`` (4,): voltage/frequency measurement lags and the thermal states, for the
    terminal voltage ``vc`` (complex pu; its magnitude's :func:`voltage_terms` ``vt``) and bus
    frequency ``fbus`` (pu)."""
    v = magnitude(vc)
    vm, fm = x[0], x[1]
    dx[0] = (v - vm) / c[COEFS.Tv]
    dx[1] = (fbus - fm) / c[COEFS.Tf]
    # thermal input I^2 Rstall with I = |Y| V of the unit's branch (running or stalled)
    ok = d[DISC.low] < 0.5
    yrun = running_admittance(c, vt, fm)
    y2run = yrun.real * yrun.real + yrun.imag * yrun.imag
    for part, run in ((2, d[DISC.runA]), (3, d[DISC.runB])):
        i2 = (y2run if ok and run > 0.5 else c[COEFS.ystall2]) * v * v
        dx[part] = (i2 * c[COEFS.Rstall] - x[part]) / c[COEFS.Tth]


@jit
def _stall_and_restart(c, d, v, dt):
    """Stall timers of both parts, stall after Tstall below Vstall, restart of part B after
    Trestart above Vrst; ``low``: the next step begins below Vstall."""
    low = v < c[COEFS.Vstall_a]
    d[DISC.low] = 1.0 * low
    for run, tst in ((DISC.runA, DISC.tstA), (DISC.runB, DISC.tstB)):
        d[tst] = d[tst] + dt if d[run] > 0.5 and low else 0.0
        if d[tst] > c[COEFS.Tstall]:
            d[run] = 0.0
    can = c[COEFS.Frst] > 0 and d[DISC.runB] < 0.5 and v > c[COEFS.Vrst]
    d[DISC.trst] = d[DISC.trst] + dt if can else 0.0
    if d[DISC.trst] > c[COEFS.Trestart]:
        d[DISC.runB] = 1.0
        d[DISC.tstB] = 0.0
        d[DISC.trst] = 0.0


@jit
def _contactor(c, d, vm):
    """Contactor drop-out below Vc1off (all below Vc2off) and reconnection above Vc2on (all
    above Vc1on), for the measured voltage ``vm`` (pu)."""
    c1off, c2off, c1on, c2on = c[COEFS.Vc1off], c[COEFS.Vc2off], c[COEFS.Vc1on], c[COEFS.Vc2on]
    trip = clip((c1off - vm) / (c1off - c2off), 0.0, 1.0) if c1off > c2off else (vm < c2off) * 1.0
    kcon = np.minimum(d[DISC.kcon], 1.0 - trip)
    kmin = np.minimum(d[DISC.kmin], kcon)
    if vm >= c2on:
        rec = clip((vm - c2on) / (c1on - c2on), 0.0, 1.0) if c1on > c2on else (vm >= c1on) * 1.0
        kcon = np.maximum(kcon, 1.0 - (1.0 - kmin) * (1.0 - rec))
    d[DISC.kcon] = kcon
    d[DISC.kmin] = 1.0 if kcon >= 1.0 else kmin


@jit
def update_discrete(c, x, d, v, dt):
    """Advance timers, stall/restart, thermal trip, contactor and UV relay of one device by
    one step: ``v`` is the terminal voltage (pu) at the end of the step, ``x`` (4,) the
    states, ``d`` (len(DISCRETE),) is updated in place."""
    vm = x[0]
    _stall_and_restart(c, d, v, dt)
    th1, th2 = c[COEFS.Th1t], c[COEFS.Th2t]
    if th1 > 0 and th2 > th1:              # thermal relay: the tripped fraction only grows
        for th, fth in ((x[2], DISC.fthA), (x[3], DISC.fthB)):
            if th > th1:
                d[fth] = np.minimum(d[fth], clip((th2 - th) / (th2 - th1), 0.0, 1.0))
    _contactor(c, d, vm)
    fuvr = c[COEFS.Fuvr]
    if fuvr > 0:                           # undervoltage relay
        for t, vtr, ttr in ((DISC.tuv1, c[COEFS.UVtr1], c[COEFS.Ttr1]), (DISC.tuv2, c[COEFS.UVtr2], c[COEFS.Ttr2])):
            d[t] = d[t] + dt if vm < vtr else 0.0
            if d[t] > ttr:
                d[DISC.kuv] = np.minimum(d[DISC.kuv], 1.0 - fuvr)

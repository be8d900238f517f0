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
from exarl.grid.models.base import Param

NAME = "ACMTBLU1"
FAMILY = "load"
STATES = ("vm", "fm", "thA", "thB")
#: discrete (event-driven) per-device, per-scenario variables, all float arrays (n, B)
DISCRETE = ("runA", "runB", "tstA", "tstB", "trst", "fthA", "fthB", "kcon", "kmin", "kuv", "tuv1", "tuv2")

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


def _power(base, expo, flag, mask):
    """``base ** expo`` where ``mask`` (0 elsewhere); ``base`` is 0 outside ``mask``.

    Cheap paths: exponent 1 or 2, and any positive exponent (then ``0 ** expo = 0`` and
    the mask is not needed); ``mask`` is a callable, evaluated only for the general case.
    """
    if flag == 1:
        return base
    if flag == 2:
        return base * base
    if flag == 3:
        return np.power(base, expo)
    out = np.zeros(base.shape)
    np.power(base, expo, out=out, where=mask())
    return out


def _running_curve(p, v):
    """Voltage terms of the running curves (P, Q) without P0/Q0, for v (n, B).

    Below Vbrk only the ``*2`` terms are non-zero, above it only the ``*1`` terms; each
    side is skipped when no unit is on it (its terms are then exactly 0).
    """
    vb = p["Vbrk_a"]
    fl = p["_flags"]
    dp = dq = 0.0
    dn = np.maximum(vb - v, 0.0)
    if dn.any():
        dp = p["Kp2"] * _power(dn, p["Np2"], fl["Np2"], lambda: v < vb)
        dq = p["Kq2"] * _power(dn, p["Nq2"], fl["Nq2"], lambda: v < vb)
    if fl["Kp1"] or fl["Kq1"]:
        up = np.maximum(v - vb, 0.0)
        if fl["Kp1"]:
            dp = dp + p["Kp1"] * _power(up, p["Np1"], fl["Np1"], lambda: v >= vb)
        if fl["Kq1"]:
            dq = dq + p["Kq1"] * _power(up, p["Nq1"], fl["Nq1"], lambda: v >= vb)
    return dp, dq


def _flags(p):
    f = {}
    for k in ("Np1", "Nq1", "Np2", "Nq2"):
        e = p[k]
        f[k] = 1 if np.all(e == 1) else (2 if np.all(e == 2) else (3 if np.all(e > 0) else 0))
    f["Kp1"] = bool(np.any(p["Kp1"] != 0))
    f["Kq1"] = bool(np.any(p["Kq1"] != 0))
    return f


def init(p, s0, v0, base_mva, where):
    """Set the derived parameters from the motor's initial consumption.

    Parameters
    ----------
    s0 : complex (n, 1), motor P + jQ at t = 0 (pu system base); only P is used, Q follows
        from CompPF (the caller makes the static remainder absorb the difference).
    v0 : float (n, 1), initial voltage magnitude (pu).
    base_mva : float, system base (MVA).

    Returns ``(x (4, n, 1), d)`` with ``d`` the discrete variables (n, 1).
    """
    problems = []
    lf = np.where(p["CompLF"] > 0, p["CompLF"], 1.0)
    p["CompLF"] = lf
    p["Vstall_a"] = p["Vstall"] * (1.0 + p["LFadj"] * (lf - 1.0))
    p["Vbrk_a"] = p["Vbrk"] * (1.0 + p["LFadj"] * (lf - 1.0))
    p["_flags"] = _flags(p)
    p["_frst"] = bool(np.any(p["Frst"] > 0))
    p["_thon"] = (p["Th1t"] > 0) & (p["Th2t"] > p["Th1t"])
    p["_thermal"] = bool(np.any(p["_thon"]))
    p["_thspan"] = np.where(p["_thon"], p["Th2t"] - p["Th1t"], 1.0)
    p["_uv"] = bool(np.any(p["Fuvr"] > 0))
    pmw = s0.real * base_mva
    p["MVA"] = pmw / lf
    p["mscale"] = p["MVA"] / base_mva
    pinit = lf
    qinit = lf * np.tan(np.arccos(np.clip(p["CompPF"], 1e-6, 1.0)))
    dp, dq = _running_curve(p, v0)
    p["P0"] = pinit - dp
    p["Q0"] = qinit - dq
    p["Ystall"] = 1.0 / (p["Rstall"] + 1j * p["Xstall"])
    p["_ystall2"] = np.abs(p["Ystall"]) ** 2
    p["_frst_on"] = p["Frst"] > 0
    for i in range(v0.shape[0]):
        if pmw[i, 0] <= 0:
            problems.append(f"{where[i]}: motor power {pmw[i, 0]:g} MW must be > 0")
        if v0[i, 0] < p["Vstall_a"][i, 0]:
            problems.append(f"{where[i]}: initial voltage {v0[i, 0]:.3f} below Vstall {p['Vstall_a'][i, 0]:.3f}")
        if p["Vc2off"][i, 0] > p["Vc1off"][i, 0] or p["Vc2on"][i, 0] > p["Vc1on"][i, 0]:
            problems.append(f"{where[i]}: need Vc2off <= Vc1off and Vc2on <= Vc1on")
    if problems:
        raise CaseError("; ".join(problems), record=NAME)
    one = np.ones_like(v0)
    zero = np.zeros_like(v0)
    d = {k: (one if k in ("runA", "runB", "fthA", "fthB", "kcon", "kmin", "kuv") else zero).copy() for k in DISCRETE}
    i0 = np.hypot(pinit, qinit) / v0
    th0 = i0 ** 2 * p["Rstall"]
    x = np.stack([v0, one, th0, th0])
    return x, d


def voltage_terms(p, v):
    """The parts of the running admittance that depend on the voltage alone, for v (n, B):
    ``(P0 + dP(v), Q0 + dQ(v), max(v, 1e-6)^2)``; see :func:`running_admittance`."""
    dp, dq = _running_curve(p, v)
    vs = np.maximum(v, 1e-6)
    vs *= vs
    return p["P0"] + dp, p["Q0"] + dq, vs


def running_admittance(p, v, fm, vt=None):
    """Admittance of one *running* unit on its running curve (motor base), (n, B) complex.

    ``vt`` may give :func:`voltage_terms` of ``v`` when the caller already has them.
    """
    pv, qv, vs = voltage_terms(p, v) if vt is None else vt
    df = fm - 1.0
    pr = pv * (1.0 + p["CmpKpf"] * df)
    qr = qv * (1.0 + p["CmpKqf"] * df)
    y = np.empty(v.shape, complex)             # (pr - j qr) / vs^2, built in place
    np.divide(pr, vs, out=y.real)
    np.divide(qr, vs, out=y.imag)
    np.negative(y.imag, out=y.imag)
    return y


def part_admittances(p, d, v, fm):
    """Unit admittances of parts A and B, each (n, B) complex, motor base."""
    yrun = running_admittance(p, v, fm)
    ok = v >= p["Vstall_a"]
    ya = np.where(ok & (d["runA"] > 0.5), yrun, p["Ystall"])
    yb = np.where(ok & (d["runB"] > 0.5), yrun, p["Ystall"])
    return ya, yb


def weights(p, d, fonline):
    """The factors of the motor admittance that change only with the discrete state and
    the shedding: ``(s_run, s_tot)``, each (n, B), system base per unit admittance.

    ``s_tot`` weighs every connected unit, ``s_run`` those of them that run; see
    :func:`admittance_w`. ``fonline`` is the fraction of the motor not shed (n, B).
    """
    scale = p["mscale"] * fonline * d["kuv"] * d["kcon"]
    wa = (1.0 - p["Frst"]) * d["fthA"]
    wb = p["Frst"] * d["fthB"]
    s_run = scale * (wa * (d["runA"] > 0.5) + wb * (d["runB"] > 0.5))
    s_tot = scale * (wa + wb)
    return s_run, s_tot


def admittance_w(p, w, v, fm, vt=None):
    """Total equivalent admittance of the motor (pu system base), (n, B) complex, from the
    :func:`weights` ``w``: running units on the running curve, the others (and every unit
    below Vstall) the stall impedance. The injection is ``-Y V``. ``vt``: as in
    :func:`running_admittance`."""
    s_run, s_tot = w
    s_ok = s_run * (v >= p["Vstall_a"])
    return s_ok * running_admittance(p, v, fm, vt) + (s_tot - s_ok) * p["Ystall"]


def admittance(p, d, v, fm, fonline):
    """Total equivalent admittance of the motor (pu system base), (n, B) complex.

    ``fonline`` is the fraction of the motor not shed (n, B). The injection is ``-Y V``.
    """
    return admittance_w(p, weights(p, d, fonline), v, fm)


def derivatives(p, x, d, v, fbus, dx, vt=None):
    """Fill ``dx`` (4, n, B): voltage/frequency measurement lags and the thermal states.

    ``vt``: as in :func:`running_admittance`.
    """
    vm, fm, tha, thb = x[0], x[1], x[2], x[3]
    np.subtract(v, vm, out=dx[0])
    dx[0] /= p["Tv"]
    np.subtract(fbus, fm, out=dx[1])
    dx[1] /= p["Tf"]
    # thermal input I^2 Rstall with I = |Y| V of the unit's branch (running or stalled)
    ok = v >= p["Vstall_a"]
    y2run = np.abs(running_admittance(p, v, fm, vt)) ** 2
    for run, th, out in ((d["runA"], tha, dx[2]), (d["runB"], thb, dx[3])):
        i2 = np.where(ok & (run > 0.5), y2run, p["_ystall2"]) * v * v
        np.multiply(i2, p["Rstall"], out=out)
        out -= th
        out /= p["Tth"]


def update_discrete(p, x, d, v, dt):
    """Advance timers, stall/restart, thermal trip, contactor and UV relay by one step.

    ``v`` is the terminal voltage magnitude at the end of the step (n, B); ``d`` is
    updated in place. Each block is skipped when nothing can change (the common case);
    the tests for that are made together, with one reduction.
    """
    vm, tha, thb = x[0], x[2], x[3]
    tsta, tstb, rb, kcon, kmin = d["tstA"], d["tstB"], d["runB"], d["kcon"], d["kmin"]
    th1 = p["Th1t"]
    c = np.empty((8,) + v.shape, bool)
    low, hot_a, hot_b = c[0], c[4], c[5]
    np.less(v, p["Vstall_a"], out=low)
    np.not_equal(tsta, 0.0, out=c[1])
    np.not_equal(tstb, 0.0, out=c[2])
    np.less(rb, 0.5, out=c[3])
    np.greater(tha, th1, out=hot_a)
    np.greater(thb, th1, out=hot_b)
    np.less(vm, p["Vc1off"], out=c[6])
    np.less(kcon, 1.0, out=c[7])
    any_low, live_a, live_b, stalled_b, any_hot_a, any_hot_b, c_low, c_open = c.reshape(8, -1).any(axis=1).tolist()
    # stall (each part separately; identical while both run)
    for run, tst, live in ((d["runA"], tsta, live_a), (rb, tstb, live_b)):
        if any_low or live:
            tst[...] = np.where((run > 0.5) & low, tst + dt, 0.0)
            run[tst > p["Tstall"]] = 0.0
    if any_low or live_b:
        stalled_b = bool((rb < 0.5).any())
    # restart of part B
    if p["_frst"] and stalled_b:
        trst = d["trst"]
        can = p["_frst_on"] & (rb < 0.5) & (v > p["Vrst"])
        trst[...] = np.where(can, trst + dt, 0.0)
        restart = trst > p["Trestart"]
        if restart.any():
            rb[restart] = 1.0
            tstb[restart] = 0.0
            trst[restart] = 0.0
    # thermal relay
    if p["_thermal"]:
        th2 = p["Th2t"]
        for th, hot, any_hot, fth in ((tha, hot_a, any_hot_a, d["fthA"]), (thb, hot_b, any_hot_b, d["fthB"])):
            if any_hot:
                f = np.minimum(np.maximum((th2 - th) / p["_thspan"], 0.0), 1.0)
                fth[...] = np.where(hot & p["_thon"], np.minimum(fth, f), fth)
    # contactor
    if c_low or c_open:
        c1off, c2off, c1on, c2on = p["Vc1off"], p["Vc2off"], p["Vc1on"], p["Vc2on"]
        band_off = np.where(c1off > c2off, c1off - c2off, 1.0)
        trip = np.where(c1off > c2off, np.clip((c1off - vm) / band_off, 0.0, 1.0), (vm < c2off) * 1.0)
        kcon[...] = np.minimum(kcon, 1.0 - trip)
        kmin[...] = np.minimum(kmin, kcon)
        band_on = np.where(c1on > c2on, c1on - c2on, 1.0)
        rec = np.where(c1on > c2on, np.clip((vm - c2on) / band_on, 0.0, 1.0), (vm >= c1on) * 1.0)
        kcon[...] = np.where(vm >= c2on, np.maximum(kcon, 1.0 - (1.0 - kmin) * (1.0 - rec)), kcon)
        kmin[kcon >= 1.0] = 1.0
    # undervoltage relay
    if p["_uv"]:
        on = p["Fuvr"] > 0
        for k, vt, tt in (("tuv1", p["UVtr1"], p["Ttr1"]), ("tuv2", p["UVtr2"], p["Ttr2"])):
            d[k][...] = np.where(on & (vm < vt), d[k] + dt, 0.0)
            d["kuv"][...] = np.where(on & (d[k] > tt), np.minimum(d["kuv"], 1.0 - p["Fuvr"]), d["kuv"])

"""CMLDMOTOR: a three-phase induction motor of the WECC composite load (motors A, B, C of
CMLDBLU2, motor type 3), with its two under-voltage trip stages.

A component of :mod:`~exarl.grid.models.cmldblu2`: its parameters are the 20 CONs of one
motor in the composite record (PSS/E order), and the composite's expansion attaches it to
the composite's load bus; no dyr record names it alone.

Per unit on the motor base ``MVA = P0 / LFm`` (``P0`` its share of the load). In the network
frame (complex phasors, synchronous speed), slip ``s``, stator resistance ``Ra``, synchronous,
transient and subtransient reactances ``X0 = Ls``, ``X' = Lp``, ``X'' = Lpp``::

    I = Y(s) (V - E'),   Y(s) = 1 / (Ra + j X'' + j (X' - X'') / (1 + j wb s T''o))
    T'o dE'/dt = -(E' - j (X0 - X') I) - j wb s T'o E'
    2H ds/dt = Tm - Te,   Te = Re(E'' conj(I)),  E'' = V - (Ra + j X'') I,
    Tm = Tm0 (1 - s)^etrq                                    (the slip held at s <= 1)

The second cage (``X''``, ``T''o``) is taken at its steady state at every instant: its
time constant (2 ms in the WECC data) is below the 5-ms step, where an explicit step of its
own equation diverges, and it settles within a step (what a simulator that keeps it as a state
computes after it). So the motor is a third-order model whose rotor circuit is the double
cage's: at rest it is the equivalent circuit
``Z(s) = Ra + j X'' + j (X' - X'') / (1 + j wb s T''o) + j (X0 - X') / (1 + j wb s T'o)``,
which :func:`init` solves for the slip that draws ``LFm``: the smallest slip, on the stable
side of the pull-out power. With ``Lpp = 0`` or ``Tppo = 0`` it is the single-cage motor
(``Y = 1 / (Ra + j X')``). In the network the motor is the Norton source ``Y E'`` behind the
admittance ``Y(s)``.

Trip stages ``i = 1, 2``: below ``Vtri`` for ``Ttri`` the fraction ``Ftri`` of the motor trips;
above ``Vrci`` for ``Trci`` it reconnects (joining the motors still running, with their
state). A stage with ``Vtri = 0`` never trips. References: WECC MVWG, "WECC Composite Load
Model Specification" (2015); PSS/E Model Library, CMLDBLU2; F. Milano, "Power System
Modelling and Scripting" (2010), the fifth-order induction machine.
"""

from __future__ import annotations

import numpy as np

from exarl.grid.errors import CaseError
from exarl.grid.models.base import LoadInit, Param, Values, coefficients, jit, packer, power

NAME = "CMLDMOTOR"
KIND = "load"
#: a component of the composite load: read from a CMLDBLU2 record, never from a record of its own
COMPONENT_OF = "CMLDBLU2"
#: a Norton source in the network (``source``), not an admittance only
NORTON = True
STATES = ("e1r", "e1i", "slip")
#: discrete variables: connected fraction, under-voltage and reconnection timers, tripped stages
DISCRETE = ("kon", "tuv1", "tuv2", "trc1", "trc2", "off1", "off2")
OMEGA_B = 2.0 * np.pi * 60.0

PARAMS = (
    Param("Mtyp", 3.0, "-", "motor type (3: three-phase induction motor)", "positive"),
    Param("LFm", 0.75, "pu", "load factor: initial P on the motor base", "positive"),
    Param("Ra", 0.04, "pu", "stator resistance", "nonnegative"),
    Param("Ls", 1.8, "pu", "synchronous reactance X0", "positive"),
    Param("Lp", 0.12, "pu", "transient reactance X'", "positive"),
    Param("Lpp", 0.104, "pu", "subtransient reactance X'' (0: single cage)", "nonnegative"),
    Param("Tpo", 0.095, "s", "transient open-circuit time constant T'o", "positive"),
    Param("Tppo", 0.0021, "s", "subtransient open-circuit time constant T''o (0: single cage)", "nonnegative"),
    Param("H", 0.1, "s", "inertia constant", "positive"),
    Param("etrq", 0.0, "-", "exponent of the mechanical torque's speed dependence"),
    Param("Vtr1", 0.7, "pu", "first trip stage voltage (0: none)", "nonnegative"),
    Param("Ttr1", 0.1, "s", "first trip stage delay", "nonnegative"),
    Param("Ftr1", 0.2, "pu", "first trip stage fraction", "fraction"),
    Param("Vrc1", 1.0, "pu", "first stage reconnection voltage", "nonnegative"),
    Param("Trc1", 99999.0, "s", "first stage reconnection delay", "nonnegative"),
    Param("Vtr2", 0.5, "pu", "second trip stage voltage (0: none)", "nonnegative"),
    Param("Ttr2", 0.02, "s", "second trip stage delay", "nonnegative"),
    Param("Ftr2", 0.7, "pu", "second trip stage fraction", "fraction"),
    Param("Vrc2", 0.7, "pu", "second stage reconnection voltage", "nonnegative"),
    Param("Trc2", 0.1, "s", "second stage reconnection delay", "nonnegative"),
)

DISC = coefficients(*DISCRETE)
COEFS = coefficients("Ra", "x0", "x1", "x2", "Tpo", "t2", "inv2h", "etrq", "Tm0", "mscale", "five",
                     "Vtr1", "Ttr1", "Ftr1", "Vrc1", "Trc1", "Vtr2", "Ttr2", "Ftr2", "Vrc2", "Trc2")


def check(p):
    """Devices whose reactances are not ``Ls > Lp >= Lpp`` or that are not type 3."""
    bad = []
    for i in range(p["Ls"].shape[0]):
        ls, lp, lpp = (float(p[k][i, 0]) for k in ("Ls", "Lp", "Lpp"))
        if p["Mtyp"][i, 0] != 3.0:
            bad.append((i, f"motor type {p['Mtyp'][i, 0]:g} is not a three-phase motor (3)"))
        elif not ls > lp >= lpp:
            bad.append((i, f"need Ls > Lp >= Lpp, got {ls:g} {lp:g} {lpp:g}"))
    return bad


def _cages(p):
    """``(X'', T''o, five)``: the subtransient reactance and time constant in effect and
    whether the second cage is modelled (n, 1) each."""
    five = (p["Lpp"] > 0) & (p["Tppo"] > 0) & (p["Lpp"] < p["Lp"])
    return np.where(five, p["Lpp"], p["Lp"]), np.where(five, p["Tppo"], 0.0), five


def impedance(p, s):
    """Steady-state input impedance (motor base) at slip ``s`` (broadcast against (n, 1))."""
    x2, t2, five = _cages(p)
    z = p["Ra"] + 1j * x2 + 1j * (p["Ls"] - p["Lp"]) / (1.0 + 1j * OMEGA_B * s * p["Tpo"])
    return z + np.where(five, 1j * (p["Lp"] - x2) / (1.0 + 1j * OMEGA_B * s * t2), 0.0)


def _slip(p, v, where) -> np.ndarray:
    """(n, 1) the smallest slip at which the motor draws ``LFm`` at voltage ``|v|``, refined
    by bisection between the grid slips around the first crossing."""
    grid = np.concatenate([[0.0], np.logspace(-6, 0, 2000)])

    def drawn(s):
        return np.real(np.abs(v) ** 2 / np.conj(impedance(p, s)))

    pg = drawn(grid[None, :])                                           # (n, len(grid))
    above = pg >= p["LFm"]
    if not np.all(above.any(axis=1)):
        i = int(np.flatnonzero(~above.any(axis=1))[0])
        raise CaseError(f"{where[i]}: load factor LFm={p['LFm'][i, 0]:g} is above the motor's pull-out power "
                        f"{pg[i].max():.3f} at {abs(v[i, 0]):.3f} pu", record=NAME)
    k = above.argmax(axis=1)[:, None]
    lo, hi = grid[k - 1], grid[k]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        low = drawn(mid) < p["LFm"]
        lo, hi = np.where(low, mid, lo), np.where(low, hi, mid)
    return 0.5 * (lo + hi)


def init(p, s0, v0, base_mva, where) -> LoadInit:
    """The steady state drawing ``P = s0.real`` (n, 1, pu system base) at the complex voltage
    ``v0`` (n, 1): ``x`` (3, n, 1), the discrete variables (all connected), the derived
    values -- the motor base ``MVA`` and its ratio ``mscale`` to the system base, the slip
    ``slip0`` and the load torque ``Tm0`` -- and the initial consumption (pu system base)."""
    v0 = np.asarray(v0, complex)
    pmw = s0.real * base_mva
    bad = np.flatnonzero(pmw[:, 0] <= 0)
    if len(bad):
        raise CaseError(f"{where[bad[0]]}: motor power {pmw[bad[0], 0]:g} MW must be > 0", record=NAME)
    x2, t2, five = _cages(p)
    s = _slip(p, v0, where)
    i0 = v0 / impedance(p, s)
    e1 = v0 - i0 * (impedance(p, s) - 1j * (p["Ls"] - p["Lp"]) / (1.0 + 1j * OMEGA_B * s * p["Tpo"]))
    te = np.real((v0 - (p["Ra"] + 1j * x2) * i0) * np.conj(i0))
    mva = pmw / p["LFm"]
    d = dict(MVA=mva, mscale=mva / base_mva, slip0=s, Tm0=te / (1.0 - s) ** p["etrq"], x0=p["Ls"], x1=p["Lp"],
             x2=x2, t2=t2, five=five * 1.0, inv2h=0.5 / p["H"])
    disc = np.zeros((v0.shape[0], len(DISCRETE)))
    disc[:, DISC.kon] = 1.0
    return LoadInit(np.stack([e1.real, e1.imag, s]), disc, Values(d), v0 * np.conj(i0) * mva / base_mva)


pack = packer(COEFS)


@jit
def voltage_terms(c, v, d):
    """No voltage-dependent admittance: ``(0, 0, 1)``."""
    return 0.0, 0.0, 1.0


@jit
def weights(c, d, fonline):
    """``(s, s)``: the system-base scale of the connected motors (``kon``) not shed."""
    s = c[COEFS.mscale] * fonline * d[DISC.kon]
    return s, s


@jit
def _y(c, s):
    """``Y(s)`` (motor base): the stator and the second cage at slip ``s``."""
    z = complex(c[COEFS.Ra], c[COEFS.x2])
    if c[COEFS.five] > 0.5:
        z += 1j * (c[COEFS.x1] - c[COEFS.x2]) / complex(1.0, OMEGA_B * s * c[COEFS.t2])
    return 1.0 / z


@jit
def admittance(c, w, v, x, vt):
    """The Norton admittance ``Y(s)`` of the connected motors (pu system base)."""
    return w[0] * _y(c, x[2])


@jit
def source(c, x, w):
    """The Norton source current ``Y(s) E'`` of the connected motors (pu system base)."""
    return w[0] * _y(c, x[2]) * complex(x[0], x[1])


@jit
def frequency(c, x):
    """Not measured (the equations run in the synchronous frame): 1."""
    return 1.0


@jit
def derivatives(c, x, d, vc, fbus, dx, vt):
    """Fill ``dx`` (3,) for the complex terminal voltage ``vc`` (pu); module docstring."""
    e1, s = complex(x[0], x[1]), x[2]
    cur = (vc - e1) * _y(c, s)
    de1 = -(e1 - 1j * (c[COEFS.x0] - c[COEFS.x1]) * cur) / c[COEFS.Tpo] - 1j * OMEGA_B * s * e1
    e2 = vc - complex(c[COEFS.Ra], c[COEFS.x2]) * cur
    te = e2.real * cur.real + e2.imag * cur.imag
    etrq = c[COEFS.etrq]
    tm = c[COEFS.Tm0] if etrq == 0.0 else c[COEFS.Tm0] * power(np.maximum(1.0 - s, 0.0), etrq)
    ds = (tm - te) * c[COEFS.inv2h]
    dx[0], dx[1] = de1.real, de1.imag
    dx[2] = 0.0 if s >= 1.0 and ds > 0.0 else ds


@jit
def _stage(d, v, dt, vtr, ttr, ftr, vrc, trc, tuv, trec, off):
    """One trip stage: trip ``ftr`` after ``ttr`` below ``vtr``, reconnect after ``trc`` above ``vrc``."""
    if d[off] < 0.5:
        d[tuv] = d[tuv] + dt if vtr > 0 and v < vtr else 0.0
        if d[tuv] > ttr:
            d[off], d[tuv] = 1.0, 0.0
            d[DISC.kon] = d[DISC.kon] - ftr
    else:
        d[trec] = d[trec] + dt if v > vrc else 0.0
        if d[trec] > trc:
            d[off], d[trec] = 0.0, 0.0
            d[DISC.kon] = d[DISC.kon] + ftr


@jit
def update_discrete(c, x, d, v, dt):
    """Advance both trip stages by one step at the terminal voltage ``v`` (pu)."""
    _stage(d, v, dt, c[COEFS.Vtr1], c[COEFS.Ttr1], c[COEFS.Ftr1], c[COEFS.Vrc1], c[COEFS.Trc1], DISC.tuv1,
           DISC.trc1, DISC.off1)
    _stage(d, v, dt, c[COEFS.Vtr2], c[COEFS.Ttr2], c[COEFS.Ftr2], c[COEFS.Vrc2], c[COEFS.Trc2], DISC.tuv2,
           DISC.trc2, DISC.off2)
    if d[DISC.kon] < 0.0:
        d[DISC.kon] = 0.0

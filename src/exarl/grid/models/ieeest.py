"""IEEEST: IEEE Std 421.5 (1981) type PSS1A-like stabiliser (PSS/E IEEEST).

One input signal (``ICS``: 1 rotor speed deviation, 3 electrical power on the machine base,
5 terminal voltage magnitude; 2, 4 and 6 -- bus frequency, accelerating power, dV/dt -- are
not modelled and rejected) through a filter, two lead-lags, a gain and a washout::

    F(s) = (1 + A5 s + A6 s^2) / ((1 + A1 s + A2 s^2) (1 + A3 s + A4 s^2))     (proper as a whole)
    Vss  = KS s T5/(1 + s T6) (1 + s T1)/(1 + s T2) (1 + s T3)/(1 + s T4) F(s) u
    Vs   = clip(Vss, LSMIN, LSMAX),  Vs = 0 if |Vt| > VCU or |Vt| < VCL  (a zero VCU/VCL: no test)

States (block order): ``f1``, ``f1d`` (1/(1 + A1 s + A2 s^2), value and rate), ``f2``,
``f2d`` ((1 + A5 s + A6 s^2)/(1 + A3 s + A4 s^2)); with A3 = A4 = 0 the numerator goes onto
the first block instead, ``(1 + A5 s + A6 s^2)/(1 + A1 s + A2 s^2)`` (the ACTIVSg2000 records:
A1 1.013, A2 0.013, A5 1.013, A6 0.113), ``ll1`` (T1/T2), ``ll2`` (T3/T4) and the
washout ``wo`` (T6). A zero denominator makes a block algebraic (:mod:`~exarl.grid.models.lag`).
The output limit is a plain clamp of an algebraic output (no state to wind up). Everything
starts at the steady state of the initial input, with output 0. ``IB`` (a remote bus) must
be 0. Reference: PSS/E Model Library (IEEEST); IEEE Std 421.5-1992 (PSS1A); ANDES
``andes/models/pss/ieeest.py`` uses the same blocks.
"""

from __future__ import annotations

import numpy as np

from exarl.grid.errors import CaseError
from exarl.grid.models.base import (
    UNLIMITED,
    ControlInit,
    Param,
    StabilizerInput,
    Values,
    clip,
    coefficients,
    jit,
    packer,
)
from exarl.grid.models.lag import lag_rate, leadlag_out, proper, second_out, second_rates, washout_out

NAME = "IEEEST"
KIND = "stabilizer"
STATES = ("f1", "f1d", "f2", "f2d", "ll1", "ll2", "wo")

PARAMS = (
    Param("MODE", None, "-", "input signal code ICS: 1 speed deviation, 3 electrical power, 5 |Vt|", "positive"),
    Param("BUSR", 0.0, "-", "remote bus IB for the input (0: the generator's own; only 0 is supported)"),
    Param("A1", 0.0, "s", "filter denominator 1 + A1 s + A2 s^2, s term", "nonnegative"),
    Param("A2", 0.0, "s^2", "filter denominator 1 + A1 s + A2 s^2, s^2 term", "nonnegative"),
    Param("A3", 0.0, "s", "filter denominator 1 + A3 s + A4 s^2, s term", "nonnegative"),
    Param("A4", 0.0, "s^2", "filter denominator 1 + A3 s + A4 s^2, s^2 term", "nonnegative"),
    Param("A5", 0.0, "s", "filter numerator 1 + A5 s + A6 s^2, s term", "nonnegative"),
    Param("A6", 0.0, "s^2", "filter numerator 1 + A5 s + A6 s^2, s^2 term", "nonnegative"),
    Param("T1", 0.0, "s", "first lead-lag, lead time constant", "nonnegative"),
    Param("T2", 0.0, "s", "first lead-lag, lag time constant", "nonnegative"),
    Param("T3", 0.0, "s", "second lead-lag, lead time constant", "nonnegative"),
    Param("T4", 0.0, "s", "second lead-lag, lag time constant", "nonnegative"),
    Param("T5", None, "s", "washout numerator time constant (s T5)", "nonnegative"),
    Param("T6", None, "s", "washout denominator time constant (1 + s T6)", "positive"),
    Param("KS", None, "pu/pu", "stabiliser gain"),
    Param("LSMAX", None, "pu", "output upper limit"),
    Param("LSMIN", None, "pu", "output lower limit"),
    Param("VCU", 0.0, "pu", "output cut-off above this terminal voltage (0: none)", "nonnegative"),
    Param("VCL", 0.0, "pu", "output cut-off below this terminal voltage (0: none)", "nonnegative"),
)

#: ``vcu``, ``vcl``: the cut-off voltages in effect (+-UNLIMITED for a zero VCU/VCL)
#: ``n1a``, ``n1b`` / ``n2a``, ``n2b``: the filter numerator's s, s^2 terms on the first / second block
COEFS = coefficients("mode", "A1", "A2", "A3", "A4", "n1a", "n1b", "n2a", "n2b", "T1", "T2", "T3", "T4", "T5",
                     "T6", "KS", "LSMAX", "LSMIN", "vcu", "vcl")

#: Input codes modelled: ICS -> the index in :data:`~exarl.grid.models.base.StabilizerInput`.
SIGNALS = {1: 0, 3: 1, 5: 2}


def signal_index(p, name: str, where, key: str = "MODE", allow_zero: bool = False) -> np.ndarray:
    """(n, 1) the :data:`SIGNALS` index of each device's input code ``p[key]`` (-1 for 0 if
    ``allow_zero``); :class:`CaseError` naming every device with another code."""
    code = p[key][:, 0]
    bad = [i for i, k in enumerate(code) if not (k in SIGNALS or (allow_zero and k == 0))]
    if bad:
        raise CaseError(f"{name}: input signal {key} must be one of {sorted(SIGNALS)}"
                        f"{' or 0' if allow_zero else ''} (1 speed deviation, 3 electrical power, 5 |Vt|; bus "
                        f"frequency, accelerating power and dV/dt are not modelled): "
                        + ", ".join(f"{where[i] if where else i}: {key}={code[i]:g}" for i in bad), record=name)
    return np.array([SIGNALS.get(int(k), -1) for k in code])[:, None]


def _numerators(p):
    """The filter numerator's ``(s, s^2)`` terms on the first and on the second block: on the
    second, unless its denominator is 1 (A3 = A4 = 0)."""
    first = (p["A3"] == 0) & (p["A4"] == 0)
    zero = np.zeros_like(p["A5"])
    return ((np.where(first, p["A5"], zero), np.where(first, p["A6"], zero)),
            (np.where(first, zero, p["A5"]), np.where(first, zero, p["A6"])))


def check(p):
    """Unrealisable blocks and unsupported options, as messages (index, text)."""
    bad = []
    n1, n2 = _numerators(p)
    ok = proper(list(n1), [p["A1"], p["A2"]]) & proper(list(n2), [p["A3"], p["A4"]])
    for i in range(p["A1"].shape[0]):
        if not ok[i, 0]:
            bad.append((i, "filter numerator A5/A6 of higher order than its denominators (A1/A2, A3/A4)"))
        for lead, lag in (("T1", "T2"), ("T3", "T4")):
            if p[lead][i, 0] > 0 and p[lag][i, 0] == 0:
                bad.append((i, f"lead-lag with {lead} > 0 needs {lag} > 0"))
        if p["BUSR"][i, 0] != 0:
            bad.append((i, f"remote input bus IB = {p['BUSR'][i, 0]:g} is not supported (use 0)"))
        if p["LSMIN"][i, 0] > p["LSMAX"][i, 0]:
            bad.append((i, "LSMIN > LSMAX"))
    return bad


def init(p, u0: StabilizerInput, where=None) -> ControlInit:
    """States at the steady state of the initial inputs ``u0`` (:data:`StabilizerInput`,
    (n, 1) each); derived: the input's index ``mode`` and the cut-off voltages in effect."""
    mode = signal_index(p, NAME, where)
    u = np.choose(mode, list(u0))
    z = np.zeros_like(u)
    (n1a, n1b), (n2a, n2b) = _numerators(p)
    d = {"mode": mode.astype(float), "n1a": n1a, "n1b": n1b, "n2a": n2a, "n2b": n2b,
         "vcu": np.where(p["VCU"] > 0, p["VCU"], UNLIMITED), "vcl": np.where(p["VCL"] > 0, p["VCL"], -UNLIMITED)}
    return ControlInit(np.stack([u, z, u, z, u, u, p["KS"] * u]), Values(d))


pack = packer(COEFS)


@jit
def _chain(c, x, u):
    """Block outputs ``(sig, f1, f2, ll1, ll2, vks, vss)`` of one device."""
    sig = u[int(c[COEFS.mode])]
    f1 = second_out(x[0], x[1], sig, c[COEFS.n1a], c[COEFS.n1b], c[COEFS.A1], c[COEFS.A2])
    f2 = second_out(x[2], x[3], f1, c[COEFS.n2a], c[COEFS.n2b], c[COEFS.A3], c[COEFS.A4])
    ll1 = leadlag_out(x[4], f2, c[COEFS.T1], c[COEFS.T2])
    ll2 = leadlag_out(x[5], ll1, c[COEFS.T3], c[COEFS.T4])
    vks = c[COEFS.KS] * ll2
    return sig, f1, f2, ll1, vks, washout_out(x[6], vks, c[COEFS.T5], c[COEFS.T6])


@jit
def output(c, x, u):
    """The stabiliser's output Vs (pu) of one device at the inputs ``u`` (:data:`StabilizerInput`)."""
    vss = clip(_chain(c, x, u)[5], c[COEFS.LSMIN], c[COEFS.LSMAX])
    vt = u[2]
    return vss if c[COEFS.vcl] <= vt <= c[COEFS.vcu] else 0.0


@jit
def derivatives(c, x, u, dx):
    """Fill ``dx`` (7,) of one device at the inputs ``u`` (:data:`StabilizerInput`)."""
    sig, f1, f2, ll1, vks, _ = _chain(c, x, u)
    dx[0], dx[1] = second_rates(x[0], x[1], sig, c[COEFS.A1], c[COEFS.A2])
    dx[2], dx[3] = second_rates(x[2], x[3], f1, c[COEFS.A3], c[COEFS.A4])
    dx[4] = lag_rate(x[4], f2, c[COEFS.T2])
    dx[5] = lag_rate(x[5], ll1, c[COEFS.T4])
    dx[6] = lag_rate(x[6], vks, c[COEFS.T6])

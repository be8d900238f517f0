"""ST2CUT: dual-input stabiliser (PSS/E ST2CUT).

Two input signals (``MODE``/``MODE2``, codes as :mod:`~exarl.grid.models.ieeest`'s ICS: 1 speed
deviation, 3 electrical power on the machine base, 5 |Vt|; 0 for the second: none), each
through a transducer, summed, washed out and phase-compensated by three lead-lags::

    IN  = K1/(1 + s T1) u1 + K2/(1 + s T2) u2
    Vss = s T3/(1 + s T4) (1 + s T5)/(1 + s T6) (1 + s T7)/(1 + s T8) (1 + s T9)/(1 + s T10) IN
    Vs  = clip(Vss, LSMIN, LSMAX),  Vs = 0 if |Vt| > VCU or |Vt| < VCL  (a zero VCU/VCL: no test)

States: ``l1``, ``l2`` (the transducers), ``wo`` (washout, T4), ``ll1``..``ll3``. A zero T1, T2,
T6, T8 or T10 makes that block algebraic; T4 > 0. Everything starts at the steady state of the
initial inputs, output 0. ANDES 2.0 compares |Vt| with VCU/VCL *plus the initial voltage*, and
turns a washout with T3 = 0 into a lag 1/(1 + s T4) where PSS/E's gives 0; the WECC 179 records
have VCU = VCL = 0 and T3 > 0 wherever K1 > 0. The remote buses (``BUSR``/``BUSR2``) must be 0.
Reference: PSS/E Model Library (ST2CUT).
"""

from __future__ import annotations

import numpy as np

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
from exarl.grid.models.ieeest import signal_index
from exarl.grid.models.lag import lag_out, lag_rate, leadlag_out, washout_out

NAME = "ST2CUT"
KIND = "stabilizer"
STATES = ("l1", "l2", "wo", "ll1", "ll2", "ll3")

PARAMS = (
    Param("MODE", None, "-", "input signal 1 code: 1 speed deviation, 3 electrical power, 5 |Vt|", "positive"),
    Param("BUSR", 0.0, "-", "remote bus for input 1 (only 0, the generator's own, is supported)"),
    Param("MODE2", 0.0, "-", "input signal 2 code (0: none; else as MODE)", "nonnegative"),
    Param("BUSR2", 0.0, "-", "remote bus for input 2 (only 0 is supported)"),
    Param("K1", None, "pu/pu", "transducer 1 gain"),
    Param("K2", 0.0, "pu/pu", "transducer 2 gain"),
    Param("T1", 0.0, "s", "transducer 1 time constant", "nonnegative"),
    Param("T2", 0.0, "s", "transducer 2 time constant", "nonnegative"),
    Param("T3", None, "s", "washout numerator time constant (s T3)", "nonnegative"),
    Param("T4", None, "s", "washout denominator time constant (1 + s T4)", "positive"),
    Param("T5", 0.0, "s", "lead-lag 1 lead time constant", "nonnegative"),
    Param("T6", 0.0, "s", "lead-lag 1 lag time constant", "nonnegative"),
    Param("T7", 0.0, "s", "lead-lag 2 lead time constant", "nonnegative"),
    Param("T8", 0.0, "s", "lead-lag 2 lag time constant", "nonnegative"),
    Param("T9", 0.0, "s", "lead-lag 3 lead time constant", "nonnegative"),
    Param("T10", 0.0, "s", "lead-lag 3 lag time constant", "nonnegative"),
    Param("LSMAX", None, "pu", "output upper limit"),
    Param("LSMIN", None, "pu", "output lower limit"),
    Param("VCU", 0.0, "pu", "output cut-off above this terminal voltage (0: none)", "nonnegative"),
    Param("VCL", 0.0, "pu", "output cut-off below this terminal voltage (0: none)", "nonnegative"),
)

#: ``mode``/``mode2``: the inputs' :data:`~exarl.grid.models.ieeest.SIGNALS` index (-1: none);
#: ``vcu``, ``vcl``: the cut-off voltages in effect (+-UNLIMITED for a zero VCU/VCL)
COEFS = coefficients("mode", "mode2", "K1", "K2", "T1", "T2", "T3", "T4", "T5", "T6", "T7", "T8", "T9", "T10",
                     "LSMAX", "LSMIN", "vcu", "vcl")


def check(p):
    """Unrealisable blocks and unsupported options, as messages (index, text)."""
    bad = []
    for i in range(p["K1"].shape[0]):
        for lead, lag in (("T5", "T6"), ("T7", "T8"), ("T9", "T10")):
            if p[lead][i, 0] > 0 and p[lag][i, 0] == 0:
                bad.append((i, f"lead-lag with {lead} > 0 needs {lag} > 0"))
        for key in ("BUSR", "BUSR2"):
            if p[key][i, 0] != 0:
                bad.append((i, f"remote input bus {key} = {p[key][i, 0]:g} is not supported (use 0)"))
        if p["LSMIN"][i, 0] > p["LSMAX"][i, 0]:
            bad.append((i, "LSMIN > LSMAX"))
    return bad


def init(p, u0: StabilizerInput, where=None) -> ControlInit:
    """States at the steady state of the initial inputs ``u0`` (:data:`StabilizerInput`,
    (n, 1) each); derived: the inputs' indices and the cut-off voltages in effect."""
    mode = signal_index(p, NAME, where)
    mode2 = signal_index(p, NAME, where, "MODE2", allow_zero=True)
    sig = np.stack(list(u0))                                           # (3, n, 1)
    u1 = np.take_along_axis(sig, mode[None], 0)[0]
    u2 = np.where(mode2 >= 0, np.take_along_axis(sig, np.maximum(mode2, 0)[None], 0)[0], 0.0)
    l1, l2 = p["K1"] * u1, p["K2"] * u2
    s = l1 + l2
    z = np.zeros_like(s)
    d = {"mode": mode.astype(float), "mode2": mode2.astype(float),
         "vcu": np.where(p["VCU"] > 0, p["VCU"], UNLIMITED), "vcl": np.where(p["VCL"] > 0, p["VCL"], -UNLIMITED)}
    return ControlInit(np.stack([l1, l2, s, z, z, z]), Values(d))


pack = packer(COEFS)


@jit
def _chain(c, x, u):
    """``(k1 u1, k2 u2, in, wo, ll1, ll2, ll3)`` of one device."""
    k1u = c[COEFS.K1] * u[int(c[COEFS.mode])]
    k2u = c[COEFS.K2] * u[int(c[COEFS.mode2])] if c[COEFS.mode2] >= 0 else 0.0
    s = lag_out(x[0], k1u, c[COEFS.T1]) + lag_out(x[1], k2u, c[COEFS.T2])
    wo = washout_out(x[2], s, c[COEFS.T3], c[COEFS.T4])
    ll1 = leadlag_out(x[3], wo, c[COEFS.T5], c[COEFS.T6])
    ll2 = leadlag_out(x[4], ll1, c[COEFS.T7], c[COEFS.T8])
    return k1u, k2u, s, wo, ll1, ll2, leadlag_out(x[5], ll2, c[COEFS.T9], c[COEFS.T10])


@jit
def output(c, x, u):
    """The stabiliser's output Vs (pu) of one device at the inputs ``u`` (:data:`StabilizerInput`)."""
    vss = clip(_chain(c, x, u)[6], c[COEFS.LSMIN], c[COEFS.LSMAX])
    return vss if c[COEFS.vcl] <= u[2] <= c[COEFS.vcu] else 0.0


@jit
def derivatives(c, x, u, dx):
    """Fill ``dx`` (6,) of one device at the inputs ``u`` (:data:`StabilizerInput`)."""
    k1u, k2u, s, wo, ll1, ll2, _ = _chain(c, x, u)
    dx[0] = lag_rate(x[0], k1u, c[COEFS.T1])
    dx[1] = lag_rate(x[1], k2u, c[COEFS.T2])
    dx[2] = lag_rate(x[2], s, c[COEFS.T4])
    dx[3] = lag_rate(x[3], wo, c[COEFS.T6])
    dx[4] = lag_rate(x[4], ll1, c[COEFS.T8])
    dx[5] = lag_rate(x[5], ll2, c[COEFS.T10])

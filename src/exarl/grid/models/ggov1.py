"""GGOV1: GE general governor-turbine model (PSS/E GGOV1).

Per unit of the turbine rating ``Trate`` (MW; the machine base MBASE when 0): the electrical
power in and the mechanical power out are converted with ``kb = MBASE / Trate``. States:
measured power ``pm`` (Tpelec), the PID's derivative filter ``xd`` (Tdgov) and integrator
``xi``, the valve stroke ``vs`` (actuator Tact), the turbine lead-lag ``xt`` (Tc/Tb), the engine
delay ``xe`` (Teng), the temperature measurement ``xs`` (lead-lag Tsa/Tsb) and ``tx`` (Tfload),
the load limiter's integrator ``xl``, the supervisory power controller ``xw`` (Kimw), the
acceleration filter ``xa`` (Ta) and the acceleration limiter's pull ``za``::

    err   = clip(dband(Pref + xw - omega - R fb, db), minerr, maxerr)
            fb: Rselect 1 measured power, -2 valve stroke, 0 none
    fsrn  = Kpgov err + xi + Kdgov (err - xd)/Tdgov
    fsrt  = Kpload (Ldref/Kturb + Wfnl - tx) + xl                  (load / temperature limiter)
    fsr   = clip(min(fsrn, fsrt) + za, Vmin, Vmax)                 (low-value select)
    d xi  = Kigov err + (Kigov/Kpgov)(fsr - fsrn)                   (PI with reset from fsr)
    d xl  = Kiload (Ldref/Kturb + Wfnl - tx) + (Kiload/Kpload)(fsr - fsrt)
    d za  = Ka (Aset - a), held at za <= 0;  a = (omega - xa)/Ta   (acceleration, pu/s)
    Tact d vs = clip(fsr - vs, Rclose Tact, Ropen Tact)             (held at Vmin..Vmax)
    wf    = vs (1 + omega) if Flag = 1 else vs                      (fuel flow)
    Pm    = LL_Tc/Tb(delay_Teng(Kturb (wf - Wfnl))) - Dm omega
    xs, tx: (1 + s Tsa)/(1 + s Tsb), then 1/(1 + s Tfload), of wf;  d xw = Kimw (Pmwset - pm)

The integrators of the two PI controllers are reset from the low-value select's output:
the one not selected follows fsr (its output stays above fsr by its proportional term), so
it takes over from the point where it binds; with Kp = 0 it integrates its error, held while
it is not selected. Simplifications, stated: the acceleration limiter is a pull ``za`` below
the other requests that accumulates ``Ka (a - Aset)`` while the acceleration exceeds Aset and
recovers at ``Ka (Aset - a)`` (PSS/E adds ``Ka DELT (Aset - a)`` to the last step's fsr, which
also caps fsr's rise at that rate when the limiter is not pulling); the transport delay
``exp(-s Teng)`` is its first-order Pade ``(1 - s Teng/2)/(1 + s Teng/2)``; Rup/Rdown must be
+-99 or 0 (no rate limit on the load limit), Dm >= 0 (the diesel form ``(1 + omega)^Dm`` of a
negative Dm is not modelled) and Rselect -1 (fsr feeding its own error) is rejected. Steady
state: err = 0, ``fsr0 = Pm0/Kturb + Wfnl``, ``Pref = R fb0``; an fsr0 outside Vmin..Vmax moves
that limit to it, a Pm0 above Ldref moves Ldref to it (the load limiter would bind; warned).
Reference: PSS/E Model Library (GGOV1); IEEE PES TR-1, "Dynamic Models for Turbine-Governors
in Power System Studies" (2013), sec. 3.4; W. I. Rowen, GE GGOV1 (PSLF).
"""

from __future__ import annotations

import numpy as np

from exarl.grid.models.base import ControlInit, Param, Values, clip, coefficients, jit, moved_limits, packer
from exarl.grid.models.lag import lag_out, lag_rate, leadlag_out

NAME = "GGOV1"
KIND = "governor"
STATES = ("pm", "xd", "xi", "vs", "xt", "xe", "xs", "tx", "xl", "xw", "xa", "za")
ELECTRICAL_POWER = True

PARAMS = (
    Param("Rselect", 1.0, "-", "droop feedback: 1 electrical power, -2 valve stroke, 0 none"),
    Param("Flag", 1.0, "-", "fuel flow: 1 proportional to speed, 0 independent of it"),
    Param("R", None, "pu", "permanent droop", "nonnegative"),
    Param("Tpelec", 0.0, "s", "electrical power transducer time constant", "nonnegative"),
    Param("maxerr", None, "pu", "speed error upper limit"),
    Param("minerr", None, "pu", "speed error lower limit"),
    Param("Kpgov", None, "pu", "governor proportional gain", "nonnegative"),
    Param("Kigov", None, "pu/s", "governor integral gain", "nonnegative"),
    Param("Kdgov", 0.0, "pu s", "governor derivative gain", "nonnegative"),
    Param("Tdgov", 0.0, "s", "governor derivative time constant", "nonnegative"),
    Param("Vmax", None, "pu", "maximum valve position"),
    Param("Vmin", None, "pu", "minimum valve position"),
    Param("Tact", None, "s", "actuator time constant", "positive"),
    Param("Kturb", None, "pu", "turbine gain", "positive"),
    Param("Wfnl", None, "pu", "no-load fuel flow", "nonnegative"),
    Param("Tb", 0.0, "s", "turbine lag time constant", "nonnegative"),
    Param("Tc", 0.0, "s", "turbine lead time constant", "nonnegative"),
    Param("Teng", 0.0, "s", "engine transport delay", "nonnegative"),
    Param("Tfload", 0.0, "s", "load limiter time constant", "nonnegative"),
    Param("Kpload", None, "pu", "load limiter proportional gain", "nonnegative"),
    Param("Kiload", None, "pu/s", "load limiter integral gain", "nonnegative"),
    Param("Ldref", None, "pu", "load limiter reference"),
    Param("Dm", 0.0, "pu", "speed sensitivity of the mechanical power", "nonnegative"),
    Param("Ropen", None, "pu/s", "maximum valve opening rate", "positive"),
    Param("Rclose", None, "pu/s", "maximum valve closing rate (negative)"),
    Param("Kimw", 0.0, "pu/s", "supervisory power controller gain", "nonnegative"),
    Param("Aset", None, "pu/s", "acceleration limiter set point", "nonnegative"),
    Param("Ka", None, "pu", "acceleration limiter gain", "nonnegative"),
    Param("Ta", None, "s", "acceleration limiter time constant", "positive"),
    Param("Trate", 0.0, "MW", "turbine rating (0: the machine base)", "nonnegative"),
    Param("db", 0.0, "pu", "speed error dead band", "nonnegative"),
    Param("Tsa", 0.0, "s", "temperature detection lead time constant", "nonnegative"),
    Param("Tsb", 0.0, "s", "temperature detection lag time constant", "nonnegative"),
    Param("Rup", 99.0, "pu/s", "load limit increase rate (99: none)"),
    Param("Rdown", -99.0, "pu/s", "load limit decrease rate (-99: none)"),
    Param("MBASE", None, "MVA", "machine base (raw generator record)", "positive", "raw"),
)

#: ``kb``: MBASE / Trate; ``vmax``, ``vmin``, ``tlim`` (Ldref/Kturb + Wfnl): the limits in
#: effect; ``Pref``, ``Pmwset``: the set points of the steady state
COEFS = coefficients("Rselect", "Flag", "R", "Tpelec", "maxerr", "minerr", "Kpgov", "Kigov", "Kdgov", "Tdgov",
                     "vmax", "vmin", "Tact", "Kturb", "Wfnl", "Tb", "Tc", "Teng", "Tfload", "Kpload", "Kiload",
                     "tlim", "Dm", "Ropen", "Rclose", "Kimw", "Aset", "Ka", "Ta", "db", "Tsa", "Tsb", "kb", "Pref",
                     "Pmwset")


def check(p):
    """Unsupported switches and forms, crossed limits and unrealisable blocks (index, text)."""
    bad = []
    for i in range(p["R"].shape[0]):
        def v(k, i=i):
            return p[k][i, 0]

        if v("Rselect") not in (1.0, 0.0, -2.0):
            bad.append((i, f"Rselect = {v('Rselect'):g} not supported (1, 0 or -2; -1 feeds fsr into its own "
                           f"error, an algebraic loop)"))
        if v("Flag") not in (0.0, 1.0):
            bad.append((i, f"Flag = {v('Flag'):g} must be 0 or 1"))
        if v("minerr") > v("maxerr"):
            bad.append((i, "minerr > maxerr"))
        if v("Vmin") > v("Vmax"):
            bad.append((i, "Vmin > Vmax"))
        if v("Rclose") >= 0:
            bad.append((i, f"Rclose = {v('Rclose'):g} must be negative"))
        if v("Kdgov") > 0 and v("Tdgov") == 0:
            bad.append((i, "derivative gain Kdgov > 0 needs Tdgov > 0"))
        if v("Tc") > 0 and v("Tb") == 0:
            bad.append((i, "turbine lead Tc > 0 needs Tb > 0"))
        if v("Tsa") > 0 and v("Tsb") == 0:
            bad.append((i, "temperature lead Tsa > 0 needs Tsb > 0"))
        if not (v("Rup") in (0.0,) or v("Rup") >= 99.0) or not (v("Rdown") in (0.0,) or v("Rdown") <= -99.0):
            bad.append((i, f"Rup = {v('Rup'):g}, Rdown = {v('Rdown'):g}: a rate limit on the load limit is not "
                           f"modelled (give +-99 or 0)"))
    return bad


def init(p, pm0, pe0, where=None) -> ControlInit:
    """States for mechanical power ``pm0`` and electrical power ``pe0`` (n, 1), machine base;
    derived: the base ratio, set points and the limits in effect (module docstring)."""
    kb = np.where(p["Trate"] > 0, p["MBASE"] / np.where(p["Trate"] > 0, p["Trate"], 1.0), 1.0)
    pmt, pet = pm0 * kb, (pm0 if pe0 is None else pe0) * kb
    fsr0 = pmt / p["Kturb"] + p["Wfnl"]
    d = moved_limits(p, (("vmax", "Vmax", fsr0 > p["Vmax"], fsr0), ("vmin", "Vmin", fsr0 < p["Vmin"], fsr0),
                         ("ldref", "Ldref", pmt > p["Ldref"], pmt)), where, NAME, "initial fuel stroke or power",
                     "moved to it")
    tlim = d.pop("ldref") / p["Kturb"] + p["Wfnl"]
    fb0 = np.select([p["Rselect"] == 1.0, p["Rselect"] == -2.0], [pet, fsr0], 0.0)
    zero = np.zeros_like(fsr0)
    d.update(kb=kb, tlim=tlim, Pref=p["R"] * fb0, Pmwset=pet)
    xl0 = np.where(p["Kpload"] > 0, fsr0, np.maximum(fsr0, d["vmax"]))  # Kpload = 0: held above fsr
    x = [pet, zero, fsr0, fsr0, pmt, pmt, fsr0, fsr0, xl0, zero, zero, zero]
    return ControlInit(np.stack(x), Values(d))


pack = packer(COEFS)


@jit
def _signals(c, x, omega):
    """``(err, fsrn, fsrt, fsr, wf)`` of one device at speed deviation ``omega``."""
    fb = x[0] if c[COEFS.Rselect] == 1.0 else (x[3] if c[COEFS.Rselect] == -2.0 else 0.0)
    e = c[COEFS.Pref] + x[9] - omega - c[COEFS.R] * fb
    db = c[COEFS.db]
    e = e - db if e > db else (e + db if e < -db else 0.0)
    err = clip(e, c[COEFS.minerr], c[COEFS.maxerr])
    deriv = c[COEFS.Kdgov] * (err - x[1]) / c[COEFS.Tdgov] if c[COEFS.Tdgov] > 0 else 0.0
    fsrn = c[COEFS.Kpgov] * err + x[2] + deriv
    wf = x[3] * (1.0 + omega) if c[COEFS.Flag] == 1.0 else x[3]
    texm = lag_out(x[7], leadlag_out(x[6], wf, c[COEFS.Tsa], c[COEFS.Tsb]), c[COEFS.Tfload])
    fsrt = c[COEFS.Kpload] * (c[COEFS.tlim] - texm) + x[8]
    fsr = clip(np.minimum(fsrn, fsrt) + x[11], c[COEFS.vmin], c[COEFS.vmax])
    return err, fsrn, fsrt, fsr, wf, texm


@jit
def _reset_rate(ki, kp, error, y, fsr):
    """The rate of a PI integrator reset from the low-value select's output ``fsr`` (``y``
    the PI's output); with ``kp = 0`` its error integrated, held while it is not selected."""
    if kp > 0:
        return ki * error + ki / kp * (fsr - y)
    r = ki * error
    return 0.0 if (y > fsr and r > 0) or (y < fsr and r < 0) else r


@jit
def pm(c, x, omega, pe):
    """Mechanical power (pu machine base) of one device at speed deviation ``omega``."""
    wf = x[3] * (1.0 + omega) if c[COEFS.Flag] == 1.0 else x[3]
    p_in = c[COEFS.Kturb] * (wf - c[COEFS.Wfnl])
    delayed = 2.0 * x[5] - p_in if c[COEFS.Teng] > 0 else p_in
    return (leadlag_out(x[4], delayed, c[COEFS.Tc], c[COEFS.Tb]) - c[COEFS.Dm] * omega) / c[COEFS.kb]


@jit
def derivatives(c, x, omega, pe, dx):
    """Fill ``dx`` (12,) for speed deviation ``omega`` and electrical power ``pe`` (pu machine
    base) of one device."""
    err, fsrn, fsrt, fsr, wf, texm = _signals(c, x, omega)
    dx[0] = lag_rate(x[0], pe * c[COEFS.kb], c[COEFS.Tpelec])
    dx[1] = lag_rate(x[1], err, c[COEFS.Tdgov])
    dx[2] = _reset_rate(c[COEFS.Kigov], c[COEFS.Kpgov], err, fsrn, fsr)
    tact = c[COEFS.Tact]
    r = clip((fsr - x[3]) / tact, c[COEFS.Rclose], c[COEFS.Ropen])
    dx[3] = 0.0 if (x[3] >= c[COEFS.vmax] and r > 0) or (x[3] <= c[COEFS.vmin] and r < 0) else r
    p_in = c[COEFS.Kturb] * (wf - c[COEFS.Wfnl])
    dx[5] = lag_rate(x[5], p_in, 0.5 * c[COEFS.Teng])
    delayed = 2.0 * x[5] - p_in if c[COEFS.Teng] > 0 else p_in
    dx[4] = lag_rate(x[4], delayed, c[COEFS.Tb])
    dx[6] = lag_rate(x[6], wf, c[COEFS.Tsb])
    dx[7] = lag_rate(x[7], leadlag_out(x[6], wf, c[COEFS.Tsa], c[COEFS.Tsb]), c[COEFS.Tfload])
    dx[8] = _reset_rate(c[COEFS.Kiload], c[COEFS.Kpload], c[COEFS.tlim] - texm, fsrt, fsr)
    rw = c[COEFS.Kimw] * (c[COEFS.Pmwset] - x[0])
    lim = 1.1 * c[COEFS.R]
    dx[9] = 0.0 if (x[9] >= lim and rw > 0) or (x[9] <= -lim and rw < 0) else rw
    dx[10] = (omega - x[10]) / c[COEFS.Ta]
    ra = c[COEFS.Ka] * (c[COEFS.Aset] - (omega - x[10]) / c[COEFS.Ta])
    dx[11] = 0.0 if (x[11] >= 0.0 and ra > 0) else ra

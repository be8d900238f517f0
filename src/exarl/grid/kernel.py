"""Compiled time stepping of :class:`exarl.grid.simulator.Simulator`: one call integrates
every scenario of the batch over a whole segment.

The scenarios are independent, so the loop is *scenario-outer*: each scenario's steps run
back to back on its own rows (a GPU port maps one scenario to one thread, with the same
functions). Scenarios may start from different operating points: the :data:`System` holds
the coefficients, initial field voltages and mechanical powers, static load admittances
at the controlled buses and Norton admittances of every operating point of the batch
(leading axis ``n_op``) and the port networks of every (operating point, topology)
combination; each scenario reads its own (:func:`_at`, the batch's ``op`` and ``base``).
One step is the modified-Euler (Heun) predictor-corrector of the simulator's
docstring, for one scenario ``s``::

    V0 = net(x);   f0 = f(x, V0);   xp = x + dt f0
    V1 = net(xp);  f1 = f(xp, V1);  x  = x + dt/2 (f0 + f1)
    motor relays and timers updated with |V1|;  V1 is the reported voltage at t + dt

``net`` (:func:`_network`): generator sources to port voltages in one product
``V = Z_g[t] E`` for the scenario's topology ``t``; the motors and shed loads are
admittances ``Y(|V|)`` at the nonlinear buses, with Norton source currents ``J(x)`` of the
motors that have an internal voltage (induction motors): ``V_n + Z_nn (Y(|V_n|) V_n) = V_lin +
Z_nn J`` solved by Newton's method to :data:`NL_TOL` in at most ``nl_iters`` updates, the
Jacobian's factors kept from step to step while they serve (:func:`_solve_nl`). ``f``
(:func:`_rhs`): the model equations of :mod:`exarl.grid.models`, device by device.

Arrays are scenario-major; the named tuples below say what each holds. Units: pu on the
system base unless a model says machine base; times in s.
"""

from __future__ import annotations

import functools
import hashlib
import types
from collections import namedtuple
from pathlib import Path

import numba
import numpy as np

from exarl.grid.models import (
    REGISTRY,
    SHIPPED,
    dispatchers,
    exciter_derivatives,
    exciter_efd,
    exciter_reads_field_current,
    exciter_reads_terminal_current,
    generator_derivatives,
    generator_field_current,
    generator_source,
    governor_derivatives,
    governor_pm,
    governor_reads_electrical_power,
    load_admittance,
    load_derivatives,
    load_frequency,
    load_has_source,
    load_source,
    load_update_discrete,
    load_voltage_terms,
    load_weights,
    stabilizer_derivatives,
    stabilizer_output,
)
from exarl.grid.models.base import jit as jit_called
from exarl.grid.models.base import jit_inline as jit
from exarl.grid.models.base import magnitude
from exarl.grid.network import lu_factor, lu_solve

# The kernel's functions are inlined into their callers (``jit``), but for the two that evaluate
# every motor's equations (``_evaluate``, ``_admittance_slope``): the Newton solve calls them at
# nine sites, and the loads' equations inlined at each made the kernel 3 x slower to compile
# (250 s against 86 s of one core with the shipped models) for 1.5 % of the 39-bus step time.

__all__ = ["Family", "Network", "System", "Batch", "Record", "work", "entry", "entry_points", "entry_points_for"]

OMEGA_B = 2.0 * np.pi * 60.0
#: tolerance of the nonlinear-bus solution: Euclidean norm of its equations' residual (pu)
NL_TOL = 1e-6
#: a kept Jacobian is refactored when an update leaves more than this share of the residual
SLOW = 0.1
#: the smallest fraction of a Newton update tried when the full one does not reduce the residual
MIN_STEP = 1.0 / 16.0
#: fixed-point passes a solve stuck at a nose takes towards the low branch before Newton goes on
SLIDE_PASSES = 8
#: |V| step of the forward difference of the loads' admittances (pu)
SLOPE_STEP = 1e-7
_TWO_PI = 2.0 * np.pi


#: One kind's devices (a family: the generators' machines, exciters, governors, stabilisers
#: or dynamic loads): ``model`` (n,) each device's model number within the kind
#: (:attr:`exarl.grid.models.ModelSpec.number`), ``dev`` (n,) owning generator (exciters,
#: governors, stabilisers; else the device itself), ``off`` / ``ns`` (n,) first column and number of its
#: states in ``x``, ``coef`` (n_op, n, n_c) rows per operating point (:func:`_at`: (n, n_c)
#: of one).
Family = namedtuple("Family", "model dev off ns coef")
#: Port-reduced network, per topology ``t`` (an (operating point, fault) combination):
#: ``zg`` (n_topo, n_port, n_gen) sources to ports, ``znn`` (n_topo, n_nl, n_nl) and ``zpn``
#: (n_topo, n_port, n_nl) nonlinear-bus injections to nonlinear buses and ports; port of
#: each generator ``gport``, nonlinear bus ``nlport``, motor ``mport``; nonlinear bus of
#: each motor ``m_nl`` and controlled bus ``ctrl_nl``; ``ys_ctrl`` (n_op, n_ctrl) static
#: admittance at the controlled buses; ``motor_ctrl`` (n_motor,) the controlled bus of each
#: motor (-1: none); ``ygen`` (n_op, n_gen) Norton admittances and ``ymach`` the same on each
#: machine's base (one operating point's: (n_ctrl,), (n_gen,), (n_gen,)).
Network = namedtuple("Network", "zg znn zpn gport nlport mport m_nl ctrl_nl ys_ctrl motor_ctrl ygen ymach")
#: The case: families ``gen``, ``exc``, ``gov``, ``pss`` (stabilisers), ``mot``; ``efd0`` / ``pm0`` (n_op, n_gen)
#: the field voltage and mechanical power of machines without exciter / governor (one
#: operating point's: (n_gen,)); ``net``; step ``dt``; ``nl_iters``; ``base_mva``.
System = namedtuple("System", "gen exc gov pss mot efd0 pm0 net dt nl_iters base_mva")
#: Per-scenario state, leading axis B: ``x`` (B, n_x), motor discrete variables ``d``
#: (B, n_motor, n_d), reported port voltages ``v`` (B, n_port), nonlinear-bus solution
#: ``vnl`` (B, n_nl), motor bus angle ``theta0`` (B, n_motor), ``online`` (B, n_ctrl)
#: load fractions, ``diverged`` / ``diverged_at`` (B,), topology of the last step ``topo``,
#: fault steps ``k_on`` / ``k_off``, topology while faulted ``code`` and otherwise ``base``,
#: operating point ``op`` (B,); the factors of the nonlinear-bus Jacobian ``jac``
#: (B, 2 n_nl, 2 n_nl), its pivots ``piv`` (B, 2 n_nl) and the topology ``tref`` (B,) it is for
#: (-1: none), ``nlcount`` (B, 2) Newton updates and factorisations so far; ``nlres`` (B,) the
#: largest residual a nonlinear-bus solution has left so far (pu).
Batch = namedtuple("Batch", "x d v vnl theta0 online diverged diverged_at topo k_on k_off code base op jac piv tref "
                            "nlcount nlres")
#: Traces of one segment, (B, n_steps, .): port voltages ``v`` at ``rport``, generator
#: ``omega`` (pu speed) and ``delta`` (rad), output ``pe`` (P + jQ), motor ``motor`` (MW + jMvar).
Record = namedtuple("Record", "rport v omega delta pe motor")
#: Scratch of one scenario: per generator the source ``e``, rotor phasor ``rot``, ``efd``,
#: ``pm``, speed deviation ``omega``, stabiliser output ``vs``; predictor state ``xp``, stage
#: derivatives ``f0`` / ``f1``, state before the step ``xprev`` (n_x,); port voltages ``vp``; per
#: nonlinear bus
#: ``vn`` (solution), ``vlin``, admittance ``ynl``, injection ``iv``, Norton source currents
#: ``jnl``, admittance slope ``dy``, residual ``fr`` (2 n_nl,), Newton update ``step`` (2 n_nl,)
#: from ``v0``, the best point of a solve ``vbest``; per motor the weights ``w`` (., 2),
#: voltage terms ``vt`` (., 3) and ``|V|`` ``vm``, bus angle ``th0`` and frequency ``fb``; ``vt_ok``:
#: ``vt`` is for ``vn``.
_Work = namedtuple("_Work", "e rot efd pm omega vs xp f0 f1 xprev vp vn vlin ynl iv jnl dy fr v0 step vbest w vt vm "
                             "th0 fb vt_ok")


@jit
def _family_at(f, o):
    """Family ``f`` at operating point ``o`` (its coefficient rows, a view)."""
    return Family(f.model, f.dev, f.off, f.ns, f.coef[o])


@jit
def _at(m, o):
    """The :data:`System` ``m`` at operating point ``o``: the per-operating-point arrays
    replaced by views of row ``o`` (what every function below takes as ``m``)."""
    n = m.net
    net = Network(n.zg, n.znn, n.zpn, n.gport, n.nlport, n.mport, n.m_nl, n.ctrl_nl, n.ys_ctrl[o], n.motor_ctrl,
                  n.ygen[o], n.ymach[o])
    return System(_family_at(m.gen, o), _family_at(m.exc, o), _family_at(m.gov, o), _family_at(m.pss, o),
                  _family_at(m.mot, o), m.efd0[o], m.pm0[o], net, m.dt, m.nl_iters, m.base_mva)


def work(m: System, n_x: int) -> _Work:
    """Scratch arrays of one scenario (reused by every scenario of a call)."""
    ng, nm, nn, npt, c = len(m.gen.model), len(m.mot.model), len(m.net.nlport), m.net.zg.shape[1], np.complex128
    return _Work(e=np.zeros(ng, c), rot=np.zeros(ng, c), efd=np.zeros(ng), pm=np.zeros(ng), omega=np.zeros(ng),
                 vs=np.zeros(ng),
                 xp=np.zeros(n_x), f0=np.zeros(n_x), f1=np.zeros(n_x), xprev=np.zeros(n_x), vp=np.zeros(npt, c),
                 vn=np.zeros(nn, c), vlin=np.zeros(nn, c), ynl=np.zeros(nn, c), iv=np.zeros(nn, c),
                 jnl=np.zeros(nn, c), dy=np.zeros(nn, c), fr=np.zeros(2 * nn), v0=np.zeros(nn, c),
                 step=np.zeros(2 * nn), vbest=np.zeros(nn, c), w=np.zeros((nm, 2)),
                 vt=np.zeros((nm, 3)), vm=np.zeros(nm), th0=np.zeros(nm), fb=np.zeros(nm), vt_ok=np.zeros(1, np.bool_))


@jit
def _motor_terms(m, vn, d, wk):
    """Each motor's |V| (``wk.vm``) and voltage terms (``wk.vt``) at nonlinear-bus voltages
    ``vn``, discrete state ``d`` (n_motor, n_d)."""
    mo = m.mot
    for j in range(len(mo.model)):
        v = magnitude(vn[m.net.m_nl[j]])
        wk.vm[j] = v
        wk.vt[j, 0], wk.vt[j, 1], wk.vt[j, 2] = load_voltage_terms(mo.model[j], mo.coef[j], v, d[j])


@jit
def _motor_weights(m, d, online, w):
    """``w`` (n_motor, 2): each motor's admittance weights for discrete state ``d`` (n_motor, n_d)."""
    mo, ctrl = m.mot, m.net.motor_ctrl
    for j in range(len(mo.model)):
        fon = online[ctrl[j]] if ctrl[j] >= 0 else 1.0
        w[j, 0], w[j, 1] = load_weights(mo.model[j], mo.coef[j], d[j], fon)


@jit
def _nl_admittance(m, x, online, wk):
    """``wk.ynl`` (n_nl,): motor admittances (at ``wk.vm``) plus the shed correction."""
    mo, net = m.mot, m.net
    wk.ynl[:] = 0.0
    for j in range(len(mo.model)):
        vt = (wk.vt[j, 0], wk.vt[j, 1], wk.vt[j, 2])
        a = mo.off[j]
        wk.ynl[net.m_nl[j]] += load_admittance(mo.model[j], mo.coef[j], (wk.w[j, 0], wk.w[j, 1]), wk.vm[j],
                                               x[a:a + mo.ns[j]], vt)
    if _any_shed(online):
        for c in range(len(net.ctrl_nl)):
            wk.ynl[net.ctrl_nl[c]] += -(1.0 - online[c]) * net.ys_ctrl[c]


@jit
def _nl_sources(m, x, wk):
    """``wk.jnl`` (n_nl,): the motors' Norton source currents (system base, injected) at
    state ``x`` and weights ``wk.w``; is any of them nonzero?"""
    mo, net = m.mot, m.net
    wk.jnl[:] = 0.0
    any_source = False
    for j in range(len(mo.model)):
        if load_has_source(mo.model[j]):
            a = mo.off[j]
            wk.jnl[net.m_nl[j]] += load_source(mo.model[j], mo.coef[j], x[a:a + mo.ns[j]], (wk.w[j, 0], wk.w[j, 1]))
            any_source = True
    return any_source


@jit
def _matvec_add(a, b, out, sign):
    """``out += sign * a @ b`` (a (p, q), b (q,), out (p,) complex)."""
    for i in range(a.shape[0]):
        acc = 0j
        for j in range(a.shape[1]):
            acc += a[i, j] * b[j]
        out[i] += sign * acc


@jit
def _copy(src, dst):
    """``dst[:] = src`` (1-d, same length), without numba's overlap-checking temporary."""
    for i in range(src.shape[0]):
        dst[i] = src[i]


@jit
def _any_shed(online):
    """Is any controlled load (partly) shed? ``online`` (n_ctrl,) fractions."""
    for c in range(online.shape[0]):
        if online[c] < 1.0:
            return True
    return False


@jit
def _residual(z, wk):
    """``wk.fr`` (2 n_nl,) the network equations' residual ``F = V + z (Y V) - V_lin`` at the
    nonlinear-bus voltages ``wk.vn`` (real and imaginary parts interleaved) and the injections
    ``wk.iv = Y V``; returns ``|F|`` (Euclidean norm, pu)."""
    n = wk.vn.shape[0]
    for j in range(n):
        wk.iv[j] = wk.ynl[j] * wk.vn[j]
    sq = 0.0
    for i in range(n):
        acc = wk.vn[i] - wk.vlin[i]
        for j in range(n):
            acc += z[i, j] * wk.iv[j]
        wk.fr[2 * i], wk.fr[2 * i + 1] = acc.real, acc.imag
        sq += acc.real * acc.real + acc.imag * acc.imag
    return np.sqrt(sq)


@jit_called
def _admittance_slope(m, x, d, wk):
    """``wk.dy`` (n_nl,): each nonlinear bus's ``dY/d|V|`` at ``wk.vm`` (a forward difference
    of :func:`_nl_admittance`'s motor admittances at weights ``wk.w``; the shed correction is
    constant)."""
    mo = m.mot
    wk.dy[:] = 0.0
    for j in range(len(mo.model)):
        k, c, v, a = mo.model[j], mo.coef[j], wk.vm[j], mo.off[j]
        w, xj, vh = (wk.w[j, 0], wk.w[j, 1]), x[a:a + mo.ns[j]], wk.vm[j] + SLOPE_STEP
        y0 = load_admittance(k, c, w, v, xj, load_voltage_terms(k, c, v, d[j]))
        y1 = load_admittance(k, c, w, vh, xj, load_voltage_terms(k, c, vh, d[j]))
        wk.dy[m.net.m_nl[j]] += (y1 - y0) / SLOPE_STEP


@jit
def _jacobian(z, wk, jac, piv):
    """``jac`` (2n, 2n): the factors (:func:`~exarl.grid.network.lu_factor`) of ``dF/dV`` at
    ``wk.vn``, real and imaginary parts interleaved: ``I + z D`` with ``D`` bus ``j``'s
    ``dI = Y dV + s Re(conj(V) dV)``, ``s = V dY/d|V| / |V|`` (a real 2 x 2 block: ``|V|`` is
    not complex-differentiable). Returns whether it could be factored."""
    n = wk.vn.shape[0]
    for j in range(n):
        y, v = wk.ynl[j], wk.vn[j]
        vm = magnitude(v)
        sv = wk.dy[j] * v / vm if vm > 0.0 else 0j
        d00, d01 = y.real + sv.real * v.real, -y.imag + sv.real * v.imag
        d10, d11 = y.imag + sv.imag * v.real, y.real + sv.imag * v.imag
        for i in range(n):
            zr, zi = z[i, j].real, z[i, j].imag
            jac[2 * i, 2 * j], jac[2 * i, 2 * j + 1] = zr * d00 - zi * d10, zr * d01 - zi * d11
            jac[2 * i + 1, 2 * j], jac[2 * i + 1, 2 * j + 1] = zi * d00 + zr * d10, zi * d01 + zr * d11
    for i in range(2 * n):
        jac[i, i] += 1.0
    return lu_factor(jac, piv)


@jit_called
def _evaluate(m, x, d, online, z, wk, terms):
    """The nonlinear-bus admittances ``wk.ynl`` at ``wk.vn`` (the motors' voltage terms
    recomputed if ``terms``) and the residual (:func:`_residual`)."""
    if terms and len(m.mot.model):
        _motor_terms(m, wk.vn, d, wk)
    _nl_admittance(m, x, online, wk)
    return _residual(z, wk)


@jit
def _newton_step(m, x, d, z, wk, ref, t, factor, slope=True):
    """``wk.step`` = ``J^-1 F`` at ``wk.vn`` (``wk.v0`` keeps ``wk.vn``), from the scenario's
    Jacobian ``ref``, refactored here first if ``factor`` (without the loads' ``dY/d|V|`` if
    not ``slope``: the step is then a fixed-point pass). False if it could not be factored."""
    jac, piv, tref, count = ref
    if factor:
        if slope:
            _admittance_slope(m, x, d, wk)
        else:
            wk.dy[:] = 0.0
        tref[0] = t if _jacobian(z, wk, jac, piv) else -1
        count[1] += 1
        if tref[0] < 0:
            return False
    _copy(wk.vn, wk.v0)
    _copy(wk.fr, wk.step)
    lu_solve(jac, piv, wk.step)
    return True


@jit
def _move(wk, lam):
    """``wk.vn = wk.v0 - lam wk.step``."""
    for j in range(wk.vn.shape[0]):
        wk.vn[j] = wk.v0[j] - lam * complex(wk.step[2 * j], wk.step[2 * j + 1])


@jit
def _solve_nl(m, t, x, d, online, iters, wk, ref):
    """``wk.vn`` solving the nonlinear-bus equations ``V + Z_nn (Y(|V|) V) = V_lin`` in topology
    ``t`` by Newton's method from the guess in ``wk.vn``, in at most ``iters`` updates, to
    :data:`NL_TOL`; ``wk.ynl`` and ``wk.iv`` are left at the solution.

    The Jacobian's factors ``ref = (jac, piv, tref, count)`` are the scenario's, kept from
    solve to solve and step to step (a chord method) while an update leaves at most
    :data:`SLOW` of the residual; else it is refactored at the point and the update redone.
    A fresh Jacobian's update that does not reduce the residual is halved (down to
    :data:`MIN_STEP`); where even that does not, the solve is at a local minimum of the
    residual -- a bolted fault can leave the loads asking more than the network delivers near
    the last solution, past the nose of a bus's P-V curve -- and takes :data:`SLIDE_PASSES`
    fixed-point passes (Newton without the loads' slope), which slide towards the low branch,
    before Newton goes on. A solve that does not converge ends at the best point it saw.
    ``count`` gets the updates and factorisations. Returns the residual left (pu; at most NL_TOL when converged)."""
    z, tref, count = m.net.znn[t], ref[2], ref[3]
    res = _evaluate(m, x, d, online, z, wk, not wk.vt_ok[0])
    best = res
    _copy(wk.vn, wk.vbest)
    for _ in range(iters):
        if res <= NL_TOL:
            break
        fresh = tref[0] != t
        if not _newton_step(m, x, d, z, wk, ref, t, fresh):
            break
        count[0] += 1
        lam = 1.0
        while True:
            _move(wk, lam)
            new = _evaluate(m, x, d, online, z, wk, True)
            if new <= SLOW * res:
                break
            if not fresh:                    # the kept Jacobian no longer serves: refactor here
                _copy(wk.v0, wk.vn)
                new = _evaluate(m, x, d, online, z, wk, True)
                if not _newton_step(m, x, d, z, wk, ref, t, True):
                    break
                fresh, lam = True, 1.0
                continue
            if new < res:
                break
            if lam <= MIN_STEP:              # no descent: past a nose, slide down to the low branch
                _copy(wk.v0, wk.vn)
                for _ in range(SLIDE_PASSES):
                    _evaluate(m, x, d, online, z, wk, True)
                    if not _newton_step(m, x, d, z, wk, ref, t, True, False):
                        break
                    _move(wk, 1.0)
                new = _evaluate(m, x, d, online, z, wk, True)
                tref[0] = -1
                break
            lam *= 0.5
        if new < best:
            best = new
            _copy(wk.vn, wk.vbest)
        res = new
    if res > best:                           # not converged: the best point seen
        _copy(wk.vbest, wk.vn)
        res = _evaluate(m, x, d, online, z, wk, True)
    return res


@jit
def _network(m, t, x, d, online, iters, from_lin, wk, ref):
    """Port voltages ``wk.vp`` (n_port,) for state ``x``, motor discrete state ``d`` and
    load fractions ``online`` in topology ``t``. ``wk.vn`` holds the nonlinear-bus
    solution: in, the first guess (``V_lin`` if ``from_lin``); out, the solution
    (:func:`_solve_nl`, ``ref`` the scenario's Jacobian). Returns the residual left there
    (pu; 0 without nonlinear admittances)."""
    net, g = m.net, m.gen
    for i in range(len(g.model)):
        wk.e[i], wk.rot[i] = generator_source(g.model[i], g.coef[i], x[g.off[i]:g.off[i] + g.ns[i]])
    wk.vp[:] = 0.0
    _matvec_add(net.zg[t], wk.e, wk.vp, 1.0)
    if len(net.nlport) == 0:
        return 0.0
    for i in range(len(net.nlport)):
        wk.vlin[i] = wk.vp[net.nlport[i]]
    n_mot = len(m.mot.model)
    if n_mot and _nl_sources(m, x, wk):   # Norton sources J: V_lin + Z_nn J
        _matvec_add(net.znn[t], wk.jnl, wk.vlin, 1.0)
    if n_mot == 0 and not _any_shed(online):    # no nonlinear admittance: V_n = V_lin exactly
        _copy(wk.vlin, wk.vn)
        return 0.0
    if from_lin:
        _copy(wk.vlin, wk.vn)
    res = _solve_nl(m, t, x, d, online, iters, wk, ref)
    wk.vt_ok[0] = False
    for i in range(len(net.nlport)):
        wk.iv[i] -= wk.jnl[i]
    _matvec_add(net.zpn[t], wk.iv, wk.vp, -1.0)
    return res


@jit
def _power(v, i):
    """``Re(v conj(i))``."""
    return v.real * i.real + v.imag * i.imag


@jit
def _rhs(m, x, d, fbus, wk, dx):
    """Fill ``dx`` (n_x,) for state ``x`` at port voltages ``wk.vp`` and nonlinear-bus
    voltages ``wk.vn`` (the motors' terminals); ``fbus`` (n_motor,) bus frequencies.

    In dependency order: the stabilisers' outputs; the exciters' field voltages (algebraic in
    their inputs for a static exciter); the governors' mechanical powers; the generators'
    derivatives. A control's derivatives need only its inputs, known once its output is: each
    is computed in its output's loop. The terminal current (the Norton source ``(E - V) y``
    of every generator model), electrical power and field current LadIfd are computed only
    for the controls that read them (the models' ``TERMINAL_CURRENT``, ``FIELD_CURRENT``,
    ``ELECTRICAL_POWER`` flags; every stabiliser reads Pe): 0 for the others."""
    gen, exc, gov, pss, mo, gport = m.gen, m.exc, m.gov, m.pss, m.mot, m.net.gport
    for i in range(len(gen.model)):
        wk.omega[i] = x[gen.off[i] + 1]
        wk.efd[i], wk.pm[i], wk.vs[i] = m.efd0[i], m.pm0[i], 0.0
    for i in range(len(pss.model)):
        a, g = pss.off[i], pss.dev[i]
        v = wk.vp[gport[g]]
        u = (wk.omega[g], _power(v, (wk.e[g] - v) * m.net.ymach[g]), magnitude(v))
        wk.vs[g] = stabilizer_output(pss.model[i], pss.coef[i], x[a:a + pss.ns[i]], u)
        stabilizer_derivatives(pss.model[i], pss.coef[i], x[a:a + pss.ns[i]], u, dx[a:a + pss.ns[i]])
    for i in range(len(exc.model)):
        a, g, k = exc.off[i], exc.dev[i], exc.model[i]
        v = wk.vp[gport[g]]
        it = (wk.e[g] - v) * m.net.ymach[g] if exciter_reads_terminal_current(k) else 0j
        ifd = 0.0
        if exciter_reads_field_current(k):
            b = gen.off[g]
            ifd = generator_field_current(gen.model[g], gen.coef[g], x[b:b + gen.ns[g]], wk.rot[g], v)
        u = (v, it, ifd, wk.vs[g])
        wk.efd[g] = exciter_efd(k, exc.coef[i], x[a:a + exc.ns[i]], u)
        exciter_derivatives(k, exc.coef[i], x[a:a + exc.ns[i]], u, dx[a:a + exc.ns[i]])
    for i in range(len(gov.model)):
        a, g, k = gov.off[i], gov.dev[i], gov.model[i]
        v = wk.vp[gport[g]]
        pe = _power(v, (wk.e[g] - v) * m.net.ymach[g]) if governor_reads_electrical_power(k) else 0.0
        wk.pm[g] = governor_pm(k, gov.coef[i], x[a:a + gov.ns[i]], wk.omega[g], pe)
        governor_derivatives(k, gov.coef[i], x[a:a + gov.ns[i]], wk.omega[g], pe, dx[a:a + gov.ns[i]])
    for i in range(len(gen.model)):
        a = gen.off[i]
        generator_derivatives(gen.model[i], gen.coef[i], x[a:a + gen.ns[i]], wk.rot[i], wk.vp[gport[i]], wk.efd[i],
                              wk.pm[i], dx[a:a + gen.ns[i]])
    if len(mo.model):
        _motor_terms(m, wk.vn, d, wk)
        wk.vt_ok[0] = True
        for j in range(len(mo.model)):
            a = mo.off[j]
            load_derivatives(mo.model[j], mo.coef[j], x[a:a + mo.ns[j]], d[j], wk.vn[m.net.m_nl[j]], fbus[j],
                             dx[a:a + mo.ns[j]], (wk.vt[j, 0], wk.vt[j, 1], wk.vt[j, 2]))


@jit
def _motor_angles(m, vp, th_ref, dt, th, fb):
    """Motor bus angles ``th`` (rad) at port voltages ``vp`` and the bus frequencies ``fb``
    (pu) from the change over one step against ``th_ref``."""
    for j in range(len(m.mot.model)):
        v = vp[m.net.mport[j]]
        th[j] = np.arctan2(v.imag, v.real)
        dth = th[j] - th_ref[j]
        if not np.abs(dth) <= np.pi:
            dth -= _TWO_PI * np.rint(dth / _TWO_PI)      # wrap to [-pi, pi]
        fb[j] = 1.0 + dth / (OMEGA_B * dt)


@jit
def _failed(x, v):
    """A non-finite state or voltage, or |V| > 5 pu."""
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            return True
    for i in range(v.shape[0]):
        if not v[i].real * v[i].real + v[i].imag * v[i].imag <= 25.0:
            return True
    return False


@jit
def _step(m, b, s, k, wk, ref):
    """One modified-Euler step of scenario ``s`` from step index ``k`` (module docstring);
    ``ref`` its factorisation (:func:`_solve_nl`)."""
    x, d, online, dt, mo = b.x[s], b.d[s], b.online[s], m.dt, m.mot
    t = b.code[s] if b.k_on[s] <= k < b.k_off[s] else b.base[s]
    changed = t != b.topo[s]
    b.topo[s] = t
    _motor_weights(m, d, online, wk.w)
    moved = _network(m, t, x, d, online, m.nl_iters, False, wk, ref)
    _motor_angles(m, wk.vp, b.theta0[s], dt, wk.th0, wk.fb)
    if changed:                          # a switching step: the angle jump is no frequency
        for j in range(len(mo.model)):
            a = mo.off[j]
            wk.fb[j] = load_frequency(mo.model[j], mo.coef[j], x[a:a + mo.ns[j]])
    _rhs(m, x, d, wk.fb, wk, wk.f0)
    for i in range(x.shape[0]):
        wk.xp[i] = wk.f0[i] * dt + x[i]
    moved = max(moved, _network(m, t, wk.xp, d, online, m.nl_iters, False, wk, ref))
    b.nlres[s] = max(b.nlres[s], moved)
    _copy(wk.th0, b.theta0[s])           # the predictor's angles: this stage's and the next step's reference
    _motor_angles(m, wk.vp, b.theta0[s], dt, wk.th0, wk.fb)
    _rhs(m, wk.xp, d, wk.fb, wk, wk.f1)
    for i in range(x.shape[0]):
        wk.xprev[i] = x[i]
        x[i] = x[i] + (wk.f0[i] + wk.f1[i]) * (0.5 * dt)
    for j in range(len(mo.model)):
        a = mo.off[j]
        load_update_discrete(mo.model[j], mo.coef[j], x[a:a + mo.ns[j]], d[j], magnitude(wk.vp[m.net.mport[j]]), dt)
    wk.vt_ok[0] = False                  # the voltage terms depend on the discrete state
    if _failed(x, wk.vp):                # flag and freeze: the last good state stays
        b.diverged[s] = True
        b.diverged_at[s] = (k + 1) * dt
        _copy(wk.xprev, x)
    else:
        _copy(wk.vp, b.v[s])


@jit
def _motor_power(m, x, d, v, online, w, out):
    """``out`` (n_motor,) complex: each motor's P + jQ (pu) at port voltages ``v``."""
    mo = m.mot
    _motor_weights(m, d, online, w)
    for j in range(len(mo.model)):
        a, vc = mo.off[j], v[m.net.mport[j]]
        vm, xj, wj = magnitude(vc), x[a:a + mo.ns[j]], (w[j, 0], w[j, 1])
        vt = load_voltage_terms(mo.model[j], mo.coef[j], vm, d[j])
        y = load_admittance(mo.model[j], mo.coef[j], wj, vm, xj, vt)
        out[j] = vc * np.conj(y * vc - load_source(mo.model[j], mo.coef[j], xj, wj))


@jit
def _record(m, b, s, i, rec, wk):
    """Row ``i`` of the traces of scenario ``s`` (state after the step)."""
    x, v, g = b.x[s], b.v[s], m.gen
    for r in range(len(rec.rport)):
        rec.v[s, i, r] = v[rec.rport[r]]
    for j in range(len(g.model)):
        a = g.off[j]
        rec.omega[s, i, j] = 1.0 + x[a + 1]
        rec.delta[s, i, j] = x[a]
        vg = v[m.net.gport[j]]
        cur = m.net.ygen[j] * (generator_source(g.model[j], g.coef[j], x[a:a + g.ns[j]])[0] - vg)
        rec.pe[s, i, j] = vg * np.conj(cur)
    _motor_power(m, x, b.d[s], v, b.online[s], wk.w, rec.motor[s, i])
    for j in range(len(m.mot.model)):
        rec.motor[s, i, j] *= m.base_mva


def entry(dispatcher, *args):
    """The compiled ``dispatcher`` for the numba types of ``args`` (loaded from the disk
    cache or compiled): calling it directly skips numba's per-call type dispatch, which
    costs ~10 us for these nested tuples of arrays, more than four batch-1 steps. It checks
    no types: every call must pass arguments of the types of ``args`` (the simulator's own
    arrays, built the same way at every reset, do)."""
    sig = tuple(numba.typeof(a) for a in args)
    dispatcher.compile(sig)
    return dispatcher.overloads[sig].entry_point


def _sources_digest() -> str:
    """SHA-256 of the sources compiled into the entry points: this module, the network
    solve and every model."""
    root = Path(__file__).parent
    files = sorted([root / "kernel.py", root / "network.py", *(root / "models").glob("*.py")])
    return hashlib.sha256(b"".join(f.read_bytes() for f in files)).hexdigest()


def _compile(key: str, ns: dict):
    """The entry points, their globals ``ns`` (the kernel's functions and dispatch, see
    :func:`entry_points`), compiled once and kept in numba's disk cache.

    Numba keys a cached function on its own source file only, not on the functions it
    calls or its globals; ``key`` (the sources' digest, :func:`_sources_digest`, and the
    models dispatched) is in each entry's closure, which numba does hash into the key, so a
    change to any model, or another set of models, compiles anew. No reference counting
    (``_nrt=False``): the arrays are the caller's and nothing is allocated.
    """
    def advance(m, b, k0, n_steps, rec, wk):
        """Integrate every scenario of ``b`` over ``n_steps`` steps from step index ``k0``
        (in place); diverged scenarios stay frozen. ``rec`` gets the traces if its arrays
        have ``n_steps`` rows (zero rows: no recording); ``wk`` is :func:`work`."""
        key  # noqa: B018 (in the cache key)
        record = rec.v.shape[1] == n_steps
        for s in range(b.x.shape[0]):
            ms, ref = _at(m, b.op[s]), (b.jac[s], b.piv[s], b.tref[s:s + 1], b.nlcount[s])
            _copy(b.vnl[s], wk.vn)
            wk.vt_ok[0] = False
            for i in range(n_steps):
                if not b.diverged[s]:
                    _step(ms, b, s, k0 + i, wk, ref)
                if record:
                    _record(ms, b, s, i, rec, wk)
            _copy(wk.vn, b.vnl[s])

    def initial_solve(m, b, iters, wk):
        """Port voltages ``b.v``, ``b.vnl`` and motor angles ``b.theta0`` of the initial
        state in topology ``b.topo``, the nonlinear buses solved from ``V_lin`` in at most
        ``iters`` Newton updates."""
        key  # noqa: B018
        for s in range(b.x.shape[0]):
            ms = _at(m, b.op[s])
            x, online = b.x[s], b.online[s]
            _motor_weights(ms, b.d[s], online, wk.w)
            wk.vt_ok[0] = False
            ref = (b.jac[s], b.piv[s], b.tref[s:s + 1], b.nlcount[s])
            _network(ms, b.topo[s], x, b.d[s], online, iters, True, wk, ref)
            _copy(wk.vp, b.v[s])
            _copy(wk.vn, b.vnl[s])
            for j in range(len(m.mot.model)):
                v = wk.vp[m.net.mport[j]]
                b.theta0[s, j] = np.arctan2(v.imag, v.real)

    def motor_power(m, b, wk, out):
        """``out`` (B, n_motor) complex: every motor's P + jQ (pu) at the voltages ``b.v``."""
        key  # noqa: B018
        for s in range(b.x.shape[0]):
            _motor_power(_at(m, b.op[s]), b.x[s], b.d[s], b.v[s], b.online[s], wk.w, out[s])

    entry = numba.njit(cache=True, error_model="numpy", _nrt=False)
    return tuple(entry(_with_globals(f, ns)) for f in (advance, initial_solve, motor_power))


def _with_globals(f, ns: dict):
    """The Python function ``f`` with the globals ``ns`` (its code, closure, name and docstring kept)."""
    g = types.FunctionType(f.__code__, ns, f.__name__, f.__defaults__, f.__closure__)
    g.__qualname__, g.__doc__ = f.__qualname__, f.__doc__
    return g


_DIGEST = _sources_digest()


@functools.cache
def entry_points(models: frozenset) -> tuple:
    """``(advance, initial_solve, motor_power)`` compiled for the models ``models`` (names):
    the kernel's functions rebuilt with globals whose dispatch (:func:`exarl.grid.models.dispatchers`)
    reaches those models only, each function inlined or called as it was compiled here. A
    model's equations are inlined at every call site of its kind, so each registered model grows
    the one kernel: with every model of the registry the 39-bus steps cost 12-15 % more than
    with their own."""
    ns = dict(globals())
    ns.update(dispatchers(models))
    for name, fn in globals().items():
        if getattr(getattr(fn, "py_func", None), "__module__", None) == __name__:
            options = {k: v for k, v in fn.targetoptions.items() if k != "nopython"}
            ns[name] = numba.njit(**options)(_with_globals(fn.py_func, ns))
    return _compile(f"{_DIGEST}:{','.join(sorted(models))}", ns)


def entry_points_for(models) -> tuple:
    """The entry points for a case of the models ``models``: compiled for the shipped cases'
    models (:data:`~exarl.grid.models.SHIPPED`) when it uses no other, else for every registered
    model -- two kernels to compile (~1.5 / 2 min of one core, then from the disk cache), not
    one per combination of models."""
    return entry_points(SHIPPED if set(models) <= SHIPPED else frozenset(REGISTRY))

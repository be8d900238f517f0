"""GENCLS: classical machine, constant voltage E' behind the transient reactance.

Equations (machine MVA base; ``omega`` is the speed *deviation*, pu)::

    E'  = E0 * exp(j delta)               (E0 fixed at its initial value)
    I   = (E' - V) / (Ra + j X'd)         (terminal current, network frame)
    Pe  = Re(E' conj(I))
    d delta / dt = omega_b * omega
    d omega / dt = ((Pm - D omega) / (1 + k omega) - Pe) / (2 H)

The dyr record has only H and D; ``Ra`` and ``X'd`` come from the generator's source
impedance ZSORCE in the raw file (PSS/E convention), passed in as ``ra``/``xs``.
``k = speed_effects``: 1 (default, PSS/E) turns the mechanical power and the damping
power into torques by dividing by the speed; 0 takes them as torques directly, as ANDES
does (``M d omega/dt = tm - te - D (omega - 1)``); see :mod:`exarl.grid.models.genrou`.
Reference: PSS/E Model Library, GENCLS; GridPACK ``classical.cpp`` (same equations).
"""

from __future__ import annotations

import numpy as np

from exarl.grid.models.base import GeneratorInit, Param, Values, coefficients, jit, packer

NAME = "GENCLS"
KIND = "generator"
STATES = ("delta", "omega")
OMEGA_B = 2.0 * np.pi * 60.0

PARAMS = (
    Param("H", None, "s", "inertia constant (machine base)", "positive"),
    Param("D", 0.0, "pu", "damping (machine base, per pu speed)", "nonnegative"),
    Param("ra", 0.0, "pu", "source resistance (raw ZSORCE, machine base)", "nonnegative", "raw"),
    Param("xs", None, "pu", "source reactance X'd (raw ZSORCE, machine base)", "positive", "raw"),
    Param("speed_effects", 1.0, "-", "1: Tm = Pm/speed (PSS/E); 0: Tm = Pm (ANDES)", "fraction", "option"),
)
COEFS = coefficients("E0", "H", "D", "speed_effects", "yr", "yi")


def admittance(p):
    """Norton admittance, shape (n, 1), machine base."""
    return 1.0 / (p["ra"] + 1j * p["xs"])


def init(p, v, s) -> GeneratorInit:
    """Initial states from the power-flow terminal voltage and output.

    Parameters
    ----------
    p : Values of (n, 1) arrays
    v : complex array (n, 1), terminal voltage (pu)
    s : complex array (n, 1), generator output P + jQ (pu machine base)

    Returns
    -------
    GeneratorInit
        ``x`` (2, n, 1); ``efd`` None; ``pm`` (n, 1) mechanical power (pu machine base);
        ``derived``: the internal voltage ``E0`` and the admittance ``yr + j yi``.
    """
    i = np.conj(s / v)
    e = v + (p["ra"] + 1j * p["xs"]) * i
    y = admittance(p)
    x = np.stack([np.angle(e), np.zeros(e.shape)])
    pm = np.real(e * np.conj(i))
    return GeneratorInit(x, None, pm, Values({"E0": np.abs(e), "yr": y.real, "yi": y.imag}))


pack = packer(COEFS)


@jit
def source(c, x):
    """``(E, exp(j delta))``: internal voltage ``E0 exp(j delta)`` (complex, pu machine
    base) of one device and its rotor position phasor."""
    rot = np.cos(x[0]) + 1j * np.sin(x[0])
    return c[COEFS.E0] * rot, rot


@jit
def field_current(c, x, rot, v):
    """0.0: no field winding, no field current."""
    return 0.0


@jit
def derivatives(c, x, rot, v, efd, pm, dx):
    """Fill ``dx`` (2,) for the rotor phasor ``rot`` (:func:`source`) and terminal voltage
    ``v`` (complex pu); returns the torque Te (pu). ``efd`` is unused (no field winding)."""
    e = c[COEFS.E0] * rot
    i = (e - v) * complex(c[COEFS.yr], c[COEFS.yi])
    te = (e * np.conj(i)).real
    w = x[1]
    dx[0] = OMEGA_B * w
    dx[1] = ((pm - c[COEFS.D] * w) / (1.0 + c[COEFS.speed_effects] * w) - te) / (2.0 * c[COEFS.H])
    return te

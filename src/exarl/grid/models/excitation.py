"""What the exciter models share besides the blocks of :mod:`~exarl.grid.models.lag` (not a
model itself): one declaration of each parameter several of them have (:data:`SHARED`), the
exciter saturation's coefficients, and the start and field voltage of an alternator-rectifier
exciter (the AC types). A model file declares what differs.
"""

from __future__ import annotations

import numpy as np

from exarl.grid.errors import CaseError
from exarl.grid.models.base import Param, jit, quadratic_saturation, saturation

SHARED: dict[str, Param] = {q.name: q for q in (
    Param("TR", 0.0, "s", "voltage transducer time constant", "nonnegative"),
    Param("TB", 0.0, "s", "lead-lag lag time constant", "nonnegative"),
    Param("TC", 0.0, "s", "lead-lag lead time constant", "nonnegative"),
    Param("KA", None, "pu", "regulator gain", "positive"),
    Param("TA", 0.0, "s", "regulator time constant", "nonnegative"),
    Param("VRMAX", None, "pu", "regulator upper limit"),
    Param("VRMIN", None, "pu", "regulator lower limit"),
    Param("VAMAX", None, "pu", "regulator (lag) upper limit"),
    Param("VAMIN", None, "pu", "regulator (lag) lower limit"),
    Param("KE", None, "pu", "exciter field proportional (self-excitation) constant"),
    Param("TE", None, "s", "exciter time constant", "positive"),
    Param("KF", 0.0, "pu", "rate feedback gain", "nonnegative"),
    Param("TF", None, "s", "rate feedback time constant", "positive"),
    Param("KC", 0.0, "pu", "rectifier loading factor (commutating reactance)", "nonnegative"),
    Param("KD", 0.0, "pu", "demagnetising factor of the field current", "nonnegative"),
    Param("E1", 0.0, "pu", "exciter output voltage at the first saturation point", "nonnegative"),
    Param("SE1", 0.0, "pu", "saturation at E1", "nonnegative"),
    Param("E2", 0.0, "pu", "exciter output voltage at the second saturation point", "nonnegative"),
    Param("SE2", 0.0, "pu", "saturation at E2", "nonnegative"),
)}
"""The parameters several exciter models declare alike, by name."""


def shared(*names: str) -> tuple[Param, ...]:
    """The :data:`SHARED` declarations of ``names``, in that order."""
    return tuple(SHARED[n] for n in names)


OUTPUT_LIMITS = (Param("VRMAX", None, "pu", "regulator output upper limit"),
                 Param("VRMIN", None, "pu", "regulator output lower limit"))
"""A clamp of the regulator's output, apart from its lag's limits (VAMAX, VAMIN)."""

SATURATION = shared("E1", "SE1", "E2", "SE2")
"""The saturation's two points, as the records give them (in this order)."""


def saturation_coefficients(p) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of the quadratic ``Se(x) = B (x - A)^2 / x`` through (E1, SE1) and (E2, SE2)
    (:func:`~exarl.grid.models.base.quadratic_saturation`); a zero E1 (E2) reads as 1.0 (1.2)."""
    return quadratic_saturation(p["SE1"], p["SE2"], np.where(p["E1"] > 0, p["E1"], 1.0),
                                np.where(p["E2"] > 0, p["E2"], 1.2))


def exciter_voltage(efd0, kc_ifd):
    """VE (n, 1) with ``VE FEX(kc_ifd / VE) = efd0``: the piece of FEX that holds its own IN
    (NaN where none does: the rectifier cannot deliver ``efd0``)."""
    i = np.asarray(kc_ifd, float)
    cand = [efd0 + 0.577 * i,                                  # IN <= 0.433: Efd = VE - 0.577 KC Ifd
            np.sqrt((efd0 ** 2 + i ** 2) / 0.75),              # IN <= 0.75: Efd^2 = 0.75 VE^2 - (KC Ifd)^2
            efd0 / 1.732 + i]                                  # IN <= 1: Efd = 1.732 (VE - KC Ifd)
    edges = [(-np.inf, 0.433), (0.433, 0.75), (0.75, 1.0)]
    ve = np.full(np.shape(efd0), np.nan)
    for c, (lo, hi) in zip(cand, edges):
        i_n = np.where(c > 0, i / np.where(c > 0, c, 1.0), np.inf)
        ve = np.where(np.isnan(ve) & (i_n > lo - 1e-12) & (i_n <= hi + 1e-12), c, ve)
    return ve


def rectifier_start(p, efd0, ifd, where, name):
    """``(VE, VFE, A, B)`` (n, 1) each of an alternator-rectifier exciter delivering field voltage
    ``efd0`` at field current ``ifd``: the exciter voltage (:func:`exciter_voltage`), its field
    voltage ``VFE = (KE + Se(VE)) VE + KD ifd`` and the saturation's coefficients;
    :class:`CaseError` naming the devices ``where`` whose rectifier cannot deliver ``efd0``."""
    sat_a, sat_b = saturation_coefficients(p)
    ve = exciter_voltage(efd0, p["KC"] * ifd)
    if np.any(np.isnan(ve)):
        bad = np.flatnonzero(np.isnan(ve[:, 0]))
        raise CaseError(f"{name} {[where[i] if where else i for i in bad]}: the rectifier cannot deliver the "
                        f"initial Efd (KC LadIfd / VE > 1): check KC", record=name)
    vfe = p["KE"] * ve + saturation.py_func(ve, sat_a, sat_b) * ve + p["KD"] * ifd
    return ve, vfe, sat_a, sat_b


@jit
def field_voltage(ve, ifd, ke, sat_a, sat_b, kd):
    """The exciter's field voltage ``VFE = (KE + Se(VE)) VE + KD LadIfd`` of one device."""
    return (ke + saturation(ve, sat_a, sat_b)) * ve + kd * ifd

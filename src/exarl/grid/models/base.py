"""Declarations shared by the dynamic models: parameter tables and their validation.

A dynamic model is a module with

* ``NAME`` (the PSS/E record name), ``FAMILY`` ("generator", "exciter", "governor",
  "load") and ``STATES`` (names of its continuous states, in block order);
* ``PARAMS``: a tuple of :class:`Param` (name as in the PSS/E dyr record, default,
  unit, meaning, validity);
* ``init``: numpy set-up over the devices, with ``p`` mapping a parameter name to an array
  of shape ``(n, 1)`` (one row per device); it adds derived values to ``p`` and returns the
  initial states ``(n_states, n, 1)``;
* ``COEFS`` (:func:`coefficients`) naming the values the equations read, and
  ``pack(p)``, the ``(n, len(COEFS))`` array of them (:func:`pack`);
* the equations, written once, for **one device in one scenario**: functions compiled by
  :func:`jit` of a coefficient row ``c`` (``COEFS`` order), the device's states ``x``
  (n_states,) and scalar inputs, filling the derivatives ``dx`` (n_states,). The
  simulator's kernel (:mod:`exarl.grid.kernel`) calls them for every device and scenario;
  the same functions compile for a GPU thread per scenario (``numba.cuda.jit(device=True)``
  of ``f.py_func``), and run as plain Python under ``NUMBA_DISABLE_JIT=1``.

Per-unit conventions: machine quantities are on the machine MVA base; the simulator
converts currents to the system base at the network interface.
"""

from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numba
import numpy as np

from exarl.grid.errors import CaseError

__all__ = ["Param", "build_params", "quadratic_saturation", "saturation", "jit", "coefficients",
           "pack", "clip", "magnitude", "jit_inline"]


def jit(fn):
    """Compile a model equation (numba nopython; IEEE float semantics, so a division by zero
    gives inf/nan, which the simulator's divergence check catches; no reference counting:
    the equations allocate nothing). ``fn.py_func`` is the Python original, usable on numpy
    arrays where it only uses arithmetic and ufuncs."""
    return numba.njit(error_model="numpy", _nrt=False)(fn)


def jit_inline(fn):
    """:func:`jit`, inlined into its callers by numba: for the small family dispatch
    functions, so that the kernel calls a model's equations directly (a call passes every
    array as a flattened struct; halving the calls saves 15 % of a step)."""
    return numba.njit(error_model="numpy", _nrt=False, inline="always")(fn)


def coefficients(*names: str):
    """A named tuple mapping each name to its column in the coefficient row (``C.H`` -> 3).

    Numba reads a module-level one as compile-time constants.
    """
    return namedtuple("Coefs", names)(*range(len(names)))


def pack(p: Mapping[str, np.ndarray], coefs) -> np.ndarray:
    """The ``(n, len(coefs))`` float array of ``p[name]`` (each (n, 1)) in ``coefs`` order."""
    return np.ascontiguousarray(np.hstack([np.broadcast_to(np.asarray(p[k], float), p[coefs._fields[0]].shape)
                                           for k in coefs._fields]))

#: Validity rules understood by :class:`Param` (a rule name -> predicate on the value).
_RULES = {
    "any": lambda v: np.isfinite(v),
    "positive": lambda v: v > 0.0,
    "nonnegative": lambda v: v >= 0.0,
    "fraction": lambda v: (v >= 0.0) & (v <= 1.0),
}


@dataclass(frozen=True)
class Param:
    """One entry of a model's parameter table."""

    name: str
    """Name as in the PSS/E dyr record (and the data layer's ``DYR_FIELDS``)."""
    default: float | None
    """Value used when the record omits it; ``None`` means the record must give it."""
    unit: str
    """Unit, e.g. ``"s"``, ``"pu"`` (machine base), ``"pu/pu"``."""
    meaning: str
    """One line saying what it is."""
    valid: str = "any"
    """Validity rule: one of ``any``, ``positive``, ``nonnegative``, ``fraction``."""


def build_params(
    name: str,
    params: Sequence[Param],
    records: Sequence[Mapping[str, Any]],
    where: Sequence[str],
    overrides: Mapping[str, float] | None = None,
) -> dict[str, np.ndarray]:
    """Turn per-device parameter dicts into validated ``(n, 1)`` arrays.

    Parameters
    ----------
    name : str
        Model name, for messages.
    params : sequence of Param
        The model's parameter table.
    records : sequence of mapping
        One mapping name -> value per device (a dyr record's ``params``).
    where : sequence of str
        One description per device for messages (``"bus 30 id 1 (file.dyr:12)"``).
    overrides : mapping, optional
        Values replacing the records' values for every device (e.g. to reproduce
        another program's effective parameters).

    Raises
    ------
    CaseError
        Listing every missing or invalid value at once, with the device it belongs to.
    """
    overrides = dict(overrides or {})
    known = {q.name for q in params}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise CaseError(f"unknown {name} parameter(s) {unknown}; known: {sorted(known)}")
    out: dict[str, np.ndarray] = {}
    problems: list[str] = []
    for q in params:
        vals = np.empty(len(records))
        for i, rec in enumerate(records):
            v = overrides.get(q.name, rec.get(q.name, q.default))
            if v is None:
                problems.append(f"{where[i]}: {q.name} missing ({q.meaning})")
                v = np.nan
            vals[i] = float(v)
            if v is not None and not bool(_RULES[q.valid](vals[i])):
                problems.append(f"{where[i]}: {q.name}={vals[i]:g} must be {q.valid} ({q.meaning}, {q.unit})")
        out[q.name] = vals[:, None]
    if problems:
        raise CaseError(f"{len(problems)} invalid {name} parameter(s): " + "; ".join(problems), record=name)
    return out


def quadratic_saturation(s1: np.ndarray, s2: np.ndarray, e1: float | np.ndarray = 1.0, e2: float | np.ndarray = 1.2):
    """Coefficients ``(A, B)`` of the PSS/E quadratic saturation ``Se(x) = B (x - A)^2 / x``.

    Fitted so that ``Se(e1) = s1`` and ``Se(e2) = s2``; ``s1 = 0`` (or ``s2 = 0``) gives no
    saturation (``B = 0``).

    >>> A, B = quadratic_saturation(np.array([0.05]), np.array([0.3]))
    >>> float(np.round(B[0] * (1.0 - A[0]) ** 2, 12)), float(np.round(B[0] * (1.2 - A[0]) ** 2 / 1.2, 12))
    (0.05, 0.3)
    """
    s1 = np.asarray(s1, float)
    s2 = np.asarray(s2, float)
    e1 = np.broadcast_to(np.asarray(e1, float), s1.shape)
    e2 = np.broadcast_to(np.asarray(e2, float), s1.shape)
    ok = (s1 > 0) & (s2 > 0)
    s1o = np.where(ok, s1, 1.0)
    s2o = np.where(ok, s2, 2.0)
    r = np.sqrt(e2 * s2o / (e1 * s1o))
    a = np.where(np.abs(r - 1.0) > 1e-12, (e2 - r * e1) / np.where(np.abs(1 - r) > 1e-12, 1.0 - r, 1.0), 0.0)
    b = np.where(ok, e1 * s1o / (e1 - a) ** 2, 0.0)
    return a, b


@jit
def saturation(x, a, b):
    """``Se(x) = B (x - A)^2 / x`` for ``x > A``, else 0 (PSS/E quadratic form); scalars
    (compiled) or arrays (``saturation.py_func``)."""
    d = np.maximum(x - a, 0.0)
    return b * d * d / np.maximum(x, 1e-6)


@jit
def magnitude(z):
    """``|z|`` as ``sqrt(re^2 + im^2)`` (within an ulp of ``abs``, without ``hypot``'s cost)."""
    return np.sqrt(z.real * z.real + z.imag * z.imag)


@jit
def clip(x, lo, hi):
    """``min(max(x, lo), hi)`` (NaN propagates, as numpy's)."""
    return np.minimum(np.maximum(x, lo), hi)

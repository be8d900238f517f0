"""Declarations shared by the dynamic models: parameter tables, frozen values, validation.

A dynamic model is one module (registered in :data:`exarl.grid.models.REGISTRY`) with

* ``NAME`` (the PSS/E record name), ``KIND`` (one of :data:`KINDS`: the component it
  attaches to) and ``STATES`` (names of its continuous states, in block order);
  ``USRLOD = True`` if the dyr file writes it as a PSS/E ``USRLOD`` user model;
* ``PARAMS``: a tuple of :class:`Param` (name, default, unit, meaning, validity, where the
  value comes from). The parameters read from the dyr record (``source="dyr"``) are
  declared in the record's PSS/E order: they *are* the record's field list;
* ``init``: numpy set-up over the devices. ``p`` is the frozen :class:`Values` of
  :func:`build_params` (name -> read-only array ``(n, 1)``, one row per device); ``init``
  never writes into it and returns the initial states ``(n_states, n, 1)`` with the
  model's *derived* values (constants of the equations, the initial operating point's
  set-points, limits moved to the initial point) as a separate :class:`Values`, in one of
  the named tuples :data:`GeneratorInit`, :data:`ControlInit`, :data:`LoadInit`;
* ``COEFS`` (:func:`coefficients`) naming the values the equations read, and
  ``pack(p, derived)``, the ``(n, len(COEFS))`` array of them (:func:`pack`); a derived
  value never has a parameter's name (a moved limit ``VMAX`` is ``vmax``);
* the equations, written once, for **one device in one scenario**: functions compiled by
  :func:`jit` of a coefficient row ``c`` (``COEFS`` order), the device's states ``x``
  (n_states,) and scalar inputs, filling the derivatives ``dx`` (n_states,). The
  simulator's kernel (:mod:`exarl.grid.kernel`) calls them for every device and scenario
  through the dispatch functions of :mod:`exarl.grid.models`; the same functions compile
  for a GPU thread per scenario (``numba.cuda.jit(device=True)`` of ``f.py_func``), and run
  as plain Python under ``NUMBA_DISABLE_JIT=1``.

Per-unit conventions: machine quantities are on the machine MVA base; the simulator
converts currents to the system base at the network interface.
"""

from __future__ import annotations

import warnings
from collections import namedtuple
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from exarl.grid.errors import CaseError

__all__ = ["KINDS", "UNLIMITED", "ExciterInput", "StabilizerInput", "Param", "Values", "GeneratorInit", "ControlInit",
           "LoadInit", "build_params",
           "quadratic_saturation", "saturation", "jit", "coefficients", "pack", "moved_limits", "clip", "magnitude",
           "power", "jit_inline"]

#: What a dynamic model attaches to: a generator's machine, its exciter, its governor or its
#: power-system stabiliser (whose output feeds the generator's exciter), or a load.
KINDS = ("generator", "exciter", "governor", "stabilizer", "load")

#: A limit that never binds (a record's 0 meaning "none"): finite, so coefficients stay finite.
UNLIMITED = 1e30

#: The inputs of an exciter, at ``init`` ((n, 1) arrays) and in the equations (a plain tuple of
#: scalars, in this order): terminal voltage phasor ``vt`` (complex pu, network frame), terminal
#: current phasor ``it`` (complex pu on the machine base, network frame, out of the machine),
#: field current ``ifd`` (LadIfd, pu on the machine base: Efd at steady state; 0 without field
#: winding) and the stabiliser output ``vs`` (VOTHSG, pu; 0 without stabiliser).
ExciterInput = namedtuple("ExciterInput", "vt it ifd vs")
#: The inputs of a stabiliser, at ``init`` ((n, 1) arrays) and in the equations (a tuple of
#: scalars): speed deviation ``omega`` (pu), electrical power ``pe`` (pu machine base) and
#: terminal voltage magnitude ``vt`` (pu).
StabilizerInput = namedtuple("StabilizerInput", "omega pe vt")

#: ``init`` of a generator model: states ``x`` (n_states, n, 1), field voltage ``efd`` and
#: mechanical power ``pm`` (n, 1) of the steady state (``efd`` None without a field winding,
#: GENCLS), ``derived`` values (:class:`Values`).
GeneratorInit = namedtuple("GeneratorInit", "x efd pm derived")
#: ``init`` of an exciter, governor or stabiliser model: states ``x`` (n_states, n, 1) and
#: ``derived``.
ControlInit = namedtuple("ControlInit", "x derived")
#: ``init`` of a load model: states ``x`` (n_states, n, 1), discrete variables ``disc``
#: (n, len(DISCRETE)), ``derived`` and the initial consumption ``s`` (n, 1) P + jQ (pu system base).
LoadInit = namedtuple("LoadInit", "x disc derived s")


def jit(fn):
    """Compile a model equation (numba nopython; IEEE float semantics, so a division by zero
    gives inf/nan, which the simulator's divergence check catches; no reference counting:
    the equations allocate nothing). ``fn.py_func`` is the Python original, usable on numpy
    arrays where it only uses arithmetic and ufuncs."""
    return numba.njit(error_model="numpy", _nrt=False)(fn)


def jit_inline(fn):
    """:func:`jit`, inlined into its callers by numba: for the small dispatch
    functions, so that the kernel calls a model's equations directly (a call passes every
    array as a flattened struct; halving the calls saves 15 % of a step)."""
    return numba.njit(error_model="numpy", _nrt=False, inline="always")(fn)


def coefficients(*names: str):
    """A named tuple mapping each name to its column in the coefficient row (``C.H`` -> 3).

    Numba reads a module-level one as compile-time constants.
    """
    return namedtuple("Coefs", names)(*range(len(names)))


def pack(p: Mapping[str, np.ndarray], derived: Mapping[str, np.ndarray], coefs) -> np.ndarray:
    """The ``(n, len(coefs))`` float array of each name of ``coefs``, in order, from the
    ``derived`` values or else the parameters ``p`` (each (n, 1))."""
    def value(k):
        return derived[k] if k in derived else p[k]

    shape = value(coefs._fields[0]).shape
    return np.ascontiguousarray(np.hstack([np.broadcast_to(np.asarray(value(k), float), shape)
                                           for k in coefs._fields]))


def packer(coefs):
    """A model's ``pack(p, derived)``: its coefficient rows (n, len(coefs)) (:func:`pack`) of
    the parameters ``p`` and ``init``'s derived values."""
    def pack_model(p, derived):
        return pack(p, derived, coefs)

    return pack_model


class Values(Mapping):
    """A frozen table of per-device values: name -> read-only array ``(n, 1)`` (one row per
    device). The parameters of a model (:func:`build_params`) and its derived values
    (``init``) are each one; neither changes once made.

    >>> v = Values({"H": [[5.0], [3.0]]})
    >>> v["H"][:, 0].tolist(), v.n
    ([5.0, 3.0], 2)
    >>> v["H"] = 1.0
    Traceback (most recent call last):
    ...
    TypeError: Values are frozen: 'H' cannot be set (a model's derived values go in the table its init returns)
    """

    __slots__ = ("_values",)

    def __init__(self, values: Mapping[str, Any]):
        frozen = {}
        for k, v in values.items():
            a = np.array(v)
            a.setflags(write=False)
            frozen[str(k)] = a
        object.__setattr__(self, "_values", frozen)

    def __getitem__(self, name: str) -> np.ndarray:
        return self._values[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __setitem__(self, name, value):
        raise TypeError(f"Values are frozen: {name!r} cannot be set (a model's derived values go in the table "
                        f"its init returns)")

    def __setattr__(self, name, value):
        raise TypeError("Values are frozen")

    @property
    def n(self) -> int:
        """Number of devices (rows)."""
        return next(iter(self._values.values())).shape[0] if self._values else 0

    def __repr__(self) -> str:
        return f"Values({', '.join(self._values)}; n={self.n})"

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
    """Name as in the PSS/E dyr record (ANDES's spelling where ANDES has the model)."""
    default: float | None
    """Value used when the record omits it; ``None`` means the record must give it."""
    unit: str
    """Unit, e.g. ``"s"``, ``"pu"`` (machine base), ``"pu/pu"``."""
    meaning: str
    """One line saying what it is."""
    valid: str = "any"
    """Validity rule: one of ``any``, ``positive``, ``nonnegative``, ``fraction``."""
    source: str = "dyr"
    """Where the value comes from: ``"dyr"``, a field of the model's dyr record (these, in
    declaration order, are the record's fields in PSS/E order); ``"raw"``, the generator's
    raw-file record (ZSORCE ``ra``, ``xs``; ``MBASE``: :data:`exarl.grid.layout.RAW_FIELDS`);
    ``"option"``, exarl's modelling choice (set by ``overrides``)."""

    def __post_init__(self) -> None:
        if self.valid not in _RULES:
            raise ValueError(f"Param {self.name}: valid must be one of {sorted(_RULES)}, not {self.valid!r}")
        if self.source not in ("dyr", "raw", "option"):
            raise ValueError(f"Param {self.name}: source must be 'dyr', 'raw' or 'option', not {self.source!r}")


def build_params(
    name: str,
    params: Sequence[Param],
    records: Sequence[Mapping[str, Any]],
    where: Sequence[str],
    overrides: Mapping[str, float] | None = None,
) -> Values:
    """Turn per-device parameter dicts into the frozen, validated ``(n, 1)`` arrays of
    :class:`Values`.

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
                rule = "finite" if q.valid == "any" else q.valid
                problems.append(f"{where[i]}: {q.name}={vals[i]:g} must be {rule} ({q.meaning}, {q.unit})")
        out[q.name] = vals[:, None]
    if problems:
        raise CaseError(f"{len(problems)} invalid {name} parameter(s): " + "; ".join(problems), record=name)
    return Values(out)


def moved_limits(p: Mapping[str, np.ndarray], limits, where: Sequence[str] | None, model: str, what: str,
                 how: str) -> dict[str, np.ndarray]:
    """The limits in effect at the initial point, as derived values.

    ``limits``: ``(name, param, beyond, value)`` per limit: ``p[param]`` where ``beyond``
    (n, 1) is False, else ``value`` (n, 1), under the derived name ``name``. Each limit that
    moves for some device is warned, in order, naming the devices (``where``, else their
    indices): ``"TGOV1 [...]: initial valve outside VMAX; VMAX moved to it"`` for ``what =
    "initial valve"``, ``how = "moved to it"``.
    """
    out = {}
    for name, param, beyond, value in limits:
        if np.any(beyond):
            devices = [where[i] if where else i for i in np.flatnonzero(beyond[:, 0])]
            warnings.warn(f"{model} {devices}: {what} outside {param}; {param} {how}", stacklevel=3)
        out[name] = np.where(beyond, value, p[param])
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
def power(base, expo):
    """``base ** expo``, exact and without ``pow`` for the common exponents 1 and 2."""
    if expo == 1.0:
        return base
    if expo == 2.0:
        return base * base
    return base ** expo


@jit
def magnitude(z):
    """``|z|`` as ``sqrt(re^2 + im^2)`` (within an ulp of ``abs``, without ``hypot``'s cost)."""
    return np.sqrt(z.real * z.real + z.imag * z.imag)


@jit
def clip(x, lo, hi):
    """``min(max(x, lo), hi)`` (NaN propagates, as numpy's)."""
    return np.minimum(np.maximum(x, lo), hi)

"""Scenarios of the FIDVR environment: the operating point, and which bus faults, when, for
how long.

>>> s = Scenario(fault_bus=4, fault_duration=0.08)
>>> s.fault_end
1.08
>>> s.operating_point.is_default
True
>>> op = Scenario(4, 1.0, 0.08, **operating_point("4load", 1.1)).operating_point
>>> op.load_scale, op.scaled_buses, op.describe()
(1.1, (504, 507, 508, 518), 'load_scale=1.1 at buses (504, 507, 508, 518)')
>>> [x.fault_bus for x in sample_scenarios(np.random.default_rng(0), 3, buses=(4, 15, 21))]  # doctest: +SKIP

Operating points
----------------
A scenario's operating point is the case's power-flow data changed by four factors (all 1
by default: the case as it is). They follow what RLGC's ``testData/IEEE39/baseCases`` raw
files do to ``IEEE39bus_multiloads_xfmr4_smallX_v30.raw``:

* ``load_scale`` multiplies P and Q (every ZIP part) of every in-service load at
  ``scaled_buses`` (bus numbers; ``None`` = every load of the case). The ``4load_perc*``
  files scale the three loads of buses 504, 507, 508 and 518, the ``allload_per*`` files
  every load of the case;
* ``gen_scale`` multiplies the scheduled P of every in-service generator (the slack's P
  follows from the power flow). The ``allload_per*`` files scale the PV generators' P
  with the loads; the ``4load_*`` files leave generation to the slack;
* ``motor_share_scale`` multiplies the initial P of the A/C motors (ACMTBLU1) at the
  scaled buses -- their share of the bus load -- while the bus's total load P and Q stay as
  they are: the static (constant-admittance) part of the bus takes the difference. The
  ``4load_acperc*`` files scale the P and Q of load ID 2 (the one carrying ACMTBLU1) and
  move the difference, rounded to whole MW / Mvar, to load ID 3 of the same bus;
* ``load_offsets`` adds ``(bus, MW, Mvar)`` of constant-power load (static in the
  dynamics) to a bus after the factors. RLGC's 110 % and 120 % files carry hand edits of
  the reactive load at buses 507 and 508 on top of the scaling (e.g. ``4load_perc110``:
  bus 508 62 Mvar less than 1.1 x its base), and the ``acperc`` files the rounding of the
  moved load; :func:`rlgc_base_case` returns a file's factors *and* these offsets, so that
  its power flow and initial state are the file's.

:func:`operating_point` gives the factors of an RLGC-style operating point by kind and
scale (any scale); :data:`RLGC_BASE_CASES` lists the twelve files.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from numbers import Real

import numpy as np

from exarl.grid.errors import ScenarioError

__all__ = ["Scenario", "OperatingPoint", "sample_scenarios", "operating_point", "rlgc_base_case",
           "TRAINING_BUSES", "TRAINING_DURATIONS", "FOUR_LOAD_BUSES", "RLGC_BASE_CASES"]

TRAINING_BUSES = (4, 15, 21)
TRAINING_DURATIONS = (0.0, 0.05, 0.08)
#: The four load buses of the 39-bus cases (each with three loads in the RLGC raw file).
FOUR_LOAD_BUSES = (504, 507, 508, 518)
#: RLGC's ``baseCases`` files (``IEEE39bus_multiloads_xfmr4_smallX_v30_<name>.raw``, the
#: ``allload`` ones with a doubled underscore for 110 and 120) by name: ``(kind, scale)``
#: for :func:`operating_point`.
RLGC_BASE_CASES: dict[str, tuple[str, float]] = {
    **{f"4load_perc{p}": ("4load", p / 100) for p in (80, 90, 110, 120)},
    **{f"allload_per{p}": ("allload", p / 100) for p in (80, 90, 110, 120)},
    **{f"4load_acperc{p}": ("acperc", p / 100) for p in (80, 90, 110, 120)},
}

#: What the ``baseCases`` files hold beyond the factors of :func:`operating_point`: bus load
#: ``(bus, MW, Mvar)`` of the file minus that of the factors applied to the base file
#: (``IEEE39bus_multiloads_xfmr4_smallX_v30.raw``); the files at 80 % and 90 % of
#: ``4load_perc`` / ``allload_per`` are the factors exactly.
_RLGC_OFFSETS: dict[str, tuple[tuple[int, float, float], ...]] = {
    "4load_perc110": ((508, 0.0, -62.0),),
    "4load_perc120": ((507, 0.0, -50.0), (508, 0.0, -80.0)),
    "allload_per110": ((508, 0.0, -62.0),),
    "allload_per120": ((507, 0.0, -50.0), (508, 0.0, -80.0)),
    "4load_acperc80": ((504, 0.0, 0.28), (507, 0.296, -0.06), (508, -0.76, -0.22), (518, 0.36, -0.06)),
    "4load_acperc90": ((504, 0.0, -0.36), (507, -1.352, 0.47), (508, 0.12, 0.89), (518, 0.68, 0.47)),
    "4load_acperc110": ((504, 0.0, 0.36), (507, 0.352, 0.53), (508, -0.12, -26.89), (518, 0.32, 0.53)),
    "4load_acperc120": ((504, 0.0, -0.28), (507, -0.296, -18.94), (508, -0.24, -29.78), (518, 0.64, -0.94)),
}

_KINDS = {"4load": "4load", "4load_perc": "4load", "allload": "allload", "allload_per": "allload",
          "acperc": "acperc", "4load_acperc": "acperc"}


def _check_factor(name: str, value) -> float:
    """``value`` as a float; :class:`~exarl.grid.errors.ScenarioError` naming ``name`` unless a
    finite number > 0."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ScenarioError(f"Scenario.{name} must be a finite number > 0, got {value!r}")
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise ScenarioError(f"Scenario.{name} must be a finite number > 0, got {value!r}")
    return v


def _check_offsets(value) -> tuple[tuple[int, float, float], ...] | None:
    """``value`` as a tuple of ``(bus, MW, Mvar)`` sorted by bus, or None."""
    if value is None:
        return None
    msg = f"Scenario.load_offsets must be a sequence of (bus, MW, Mvar) or None, got {value!r}"
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise ScenarioError(msg)
    out = {}
    for item in value:
        if isinstance(item, (str, bytes)) or not isinstance(item, Sequence) or len(item) != 3:
            raise ScenarioError(msg)
        b, p, q = item
        if isinstance(b, (bool, np.bool_)) or not isinstance(b, (int, np.integer)):
            raise ScenarioError(f"Scenario.load_offsets: bus must be an integer bus number, got {b!r}")
        for name, x in (("MW", p), ("Mvar", q)):
            if isinstance(x, bool) or not isinstance(x, Real) or not math.isfinite(float(x)):
                raise ScenarioError(f"Scenario.load_offsets: {name} of bus {b} must be a finite number, got {x!r}")
        if int(b) in out:
            raise ScenarioError(f"Scenario.load_offsets: bus {b} appears twice")
        out[int(b)] = (int(b), float(p), float(q))
    return tuple(out[b] for b in sorted(out)) or None


def _check_buses(value) -> tuple[int, ...] | None:
    """``value`` as a sorted tuple of distinct bus numbers, or None."""
    if value is None:
        return None
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray, set, frozenset)):
        raise ScenarioError(f"Scenario.scaled_buses must be a sequence of bus numbers or None, got {value!r}")
    out = []
    for b in value:
        if isinstance(b, (bool, np.bool_)) or not isinstance(b, (int, np.integer)):
            raise ScenarioError(f"Scenario.scaled_buses must hold integer bus numbers, got {b!r} in {value!r}")
        out.append(int(b))
    if not out:
        raise ScenarioError("Scenario.scaled_buses must name at least one bus (None: every load)")
    return tuple(sorted(set(out)))


@dataclass(frozen=True)
class OperatingPoint:
    """A scenario's operating point: the operating-point fields of :class:`Scenario` (module
    docstring), normalised so that equal operating points compare (and hash) equal:
    ``scaled_buses`` is a sorted tuple, and None when neither load factor differs from 1."""

    load_scale: float = 1.0
    scaled_buses: tuple[int, ...] | None = None
    motor_share_scale: float = 1.0
    gen_scale: float = 1.0
    load_offsets: tuple[tuple[int, float, float], ...] | None = None

    @property
    def is_default(self) -> bool:
        """The case's own operating point (every factor 1, no offsets)."""
        return (self.load_scale == 1.0 and self.motor_share_scale == 1.0 and self.gen_scale == 1.0
                and self.load_offsets is None)

    def describe(self) -> str:
        """Short text for messages, e.g. ``"load_scale=1.2 at buses (504, 507)"``."""
        if self.is_default:
            return "the case's operating point"
        where = "every bus" if self.scaled_buses is None else f"buses {self.scaled_buses}"
        parts = [f"{k}={getattr(self, k)!r}" for k in ("load_scale", "motor_share_scale", "gen_scale")
                 if getattr(self, k) != 1.0]
        if self.load_scale != 1.0 or self.motor_share_scale != 1.0:
            parts.append(f"at {where}")
        if self.load_offsets is not None:
            parts.append(f"load_offsets={self.load_offsets!r}")
        return " ".join(parts)


@dataclass(frozen=True)
class Scenario:
    """One episode: the operating point and a bolted three-phase fault at a bus,
    self-cleared. Frozen and hashable; the operating-point fields are checked on
    construction (:class:`~exarl.grid.errors.ScenarioError`, a ``ValueError``, naming the field)."""

    fault_bus: int | None = None
    """Bus number of the fault; ``None`` (or a zero duration) means no fault."""
    fault_start: float = 1.0
    """Fault inception time (s)."""
    fault_duration: float = 0.0
    """Fault duration (s); 0 = no fault."""
    seed: int | None = None
    """Free for the caller (e.g. the env's episode seed); the simulator ignores it."""
    load_scale: float = 1.0
    """Factor on P and Q of the loads at ``scaled_buses`` (finite, > 0)."""
    scaled_buses: tuple[int, ...] | None = None
    """Bus numbers whose loads ``load_scale`` and ``motor_share_scale`` act on; None = every
    load of the case. Stored sorted, without repeats."""
    motor_share_scale: float = 1.0
    """Factor on the A/C motors' initial P at ``scaled_buses``, the bus totals unchanged
    (finite, > 0)."""
    gen_scale: float = 1.0
    """Factor on the scheduled P of every in-service generator (finite, > 0)."""
    load_offsets: tuple[tuple[int, float, float], ...] | None = None
    """``(bus, MW, Mvar)`` of constant-power load added to a bus after the factors (static in
    the dynamics); stored sorted by bus. None = none."""

    def __post_init__(self) -> None:
        for name in ("load_scale", "motor_share_scale", "gen_scale"):
            object.__setattr__(self, name, _check_factor(name, getattr(self, name)))
        object.__setattr__(self, "scaled_buses", _check_buses(self.scaled_buses))
        object.__setattr__(self, "load_offsets", _check_offsets(self.load_offsets))

    @property
    def fault_end(self) -> float:
        return round(self.fault_start + self.fault_duration, 12)

    @property
    def has_fault(self) -> bool:
        return self.fault_bus is not None and self.fault_duration > 0

    @property
    def operating_point(self) -> OperatingPoint:
        """The scenario's :class:`OperatingPoint` (normalised; the simulator's cache key)."""
        buses = self.scaled_buses if (self.load_scale != 1.0 or self.motor_share_scale != 1.0) else None
        return OperatingPoint(self.load_scale, buses, self.motor_share_scale, self.gen_scale, self.load_offsets)


def operating_point(kind: str, scale: float, buses: Sequence[int] = FOUR_LOAD_BUSES) -> dict:
    """The :class:`Scenario` fields of an RLGC-style operating point.

    Parameters
    ----------
    kind : {"4load", "allload", "acperc"}
        ``"4load"``: the loads of ``buses`` times ``scale`` (P and Q), generation unchanged
        (RLGC ``4load_perc*``); ``"allload"``: every load and every generator's scheduled P
        times ``scale`` (``allload_per*``); ``"acperc"``: the A/C motors' share of the load
        of ``buses`` times ``scale``, the bus totals unchanged (``4load_acperc*``). The
        names of the files (``"4load_perc"``, ``"allload_per"``, ``"4load_acperc"``) work
        too.
    scale : float
        The factor (RLGC: 0.8, 0.9, 1.1, 1.2), finite and > 0.
    buses : sequence of int
        The scaled buses of ``"4load"`` and ``"acperc"`` (default: 504, 507, 508, 518).

    Returns
    -------
    dict
        Keyword arguments of :class:`Scenario`, e.g.
        ``Scenario(4, 1.0, 0.08, **operating_point("allload", 0.9))`` or
        ``dataclasses.replace(scenario, **operating_point("acperc", 1.2))``.

    >>> operating_point("allload", 0.9)
    {'load_scale': 0.9, 'scaled_buses': None, 'motor_share_scale': 1.0, 'gen_scale': 0.9}
    """
    k = _KINDS.get(str(kind).lower())
    if k is None:
        raise ScenarioError(f"operating point kind must be one of 4load, allload, acperc, got {kind!r}")
    s = _check_factor("load_scale" if k != "acperc" else "motor_share_scale", scale)
    if k == "4load":
        return dict(load_scale=s, scaled_buses=_check_buses(buses), motor_share_scale=1.0, gen_scale=1.0)
    if k == "allload":
        return dict(load_scale=s, scaled_buses=None, motor_share_scale=1.0, gen_scale=s)
    return dict(load_scale=1.0, scaled_buses=_check_buses(buses), motor_share_scale=s, gen_scale=1.0)


def rlgc_base_case(name: str) -> dict:
    """The :class:`Scenario` fields that reproduce one of RLGC's ``baseCases`` files (a key
    of :data:`RLGC_BASE_CASES`, e.g. ``"4load_perc110"``): :func:`operating_point` of its
    kind and scale plus the file's ``load_offsets`` (module docstring). The power flow of
    ``ieee39_rlgc`` at these fields is that of the file, to the Newton tolerance.

    >>> rlgc_base_case("4load_perc110")["load_offsets"]
    ((508, 0.0, -62.0),)
    """
    if name not in RLGC_BASE_CASES:
        raise ScenarioError(f"not an RLGC base case: {name!r} (one of {', '.join(RLGC_BASE_CASES)})")
    return {**operating_point(*RLGC_BASE_CASES[name]), "load_offsets": _RLGC_OFFSETS.get(name)}


def sample_scenarios(rng: np.random.Generator, n: int, buses: Sequence[int] = TRAINING_BUSES,
                     durations: Sequence[float] = TRAINING_DURATIONS, fault_start: float = 1.0,
                     operating_points: Sequence[Mapping] | None = None) -> list[Scenario]:
    """``n`` scenarios with bus and duration drawn uniformly from ``buses`` x ``durations``.

    ``operating_points``: optional sequence of :class:`Scenario` field dicts (e.g.
    ``[operating_point(*RLGC_BASE_CASES[name]) for name in RLGC_BASE_CASES]``, or ``{}`` for
    the case's own), one drawn uniformly per scenario after the faults (the draws of bus and
    duration are those without it).
    """
    b = rng.choice(np.asarray(buses), size=n)
    d = rng.choice(np.asarray(durations, float), size=n)
    if operating_points is None:
        return [Scenario(int(bi), fault_start, float(di)) for bi, di in zip(b, d)]
    ops = list(operating_points)
    if not ops:
        raise ScenarioError("operating_points must hold at least one operating point")
    k = rng.integers(0, len(ops), size=n)
    return [Scenario(int(bi), fault_start, float(di), **ops[ki]) for bi, di, ki in zip(b, d, k)]

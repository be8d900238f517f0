"""Fault scenario sets of the load-shedding application: the training cases, cases never
trained on, operating points, and user files.

>>> [(s.fault_bus, s.fault_duration) for s in TRAIN][:3]
[(4, 0.05), (4, 0.08), (15, 0.05)]
>>> len(UNSEEN), len(TRAIN_OPERATING_POINTS), len(TRAIN_ROBUST)
(27, 91, 57)
"""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from exarl.errors import ConfigError, EnvError, cut
from exarl.grid.scenario import RLGC_BASE_CASES, Scenario, operating_point

TRAIN = tuple(Scenario(bus, 1.0, duration) for bus in (4, 15, 21) for duration in (0.05, 0.08)) + (Scenario(),)
"""The paper's training faults (buses 4, 15, 21 cleared after 0.05 or 0.08 s at t = 1 s) and the
no-fault episode: 7 cases."""

UNSEEN = (
    tuple(Scenario(bus, 1.0, 0.1) for bus in (4, 15, 21))
    + tuple(Scenario(bus, 1.0, duration) for bus in (3, 5, 6, 7, 8, 14, 16, 17, 18) for duration in (0.05, 0.1))
    + tuple(Scenario(bus, 1.0, 0.1) for bus in (2, 9, 24, 26, 27, 39))
)
"""27 faults never trained on: 0.1-s faults at the training buses (bus 15 is the paper's Fig. 3b
case), faults near the motor loads at nine other buses (0.05 and 0.1 s; all stall motors and
delay the recovery without shedding) and six remote 0.1-s faults that recover without help."""

OPERATING_POINTS: dict[str, dict] = {"base": {}, **{name: operating_point(*kind_scale)
                                                    for name, kind_scale in RLGC_BASE_CASES.items()}}
"""The case's own operating point and RLGC's twelve ``baseCases`` (load of the four load buses,
all load with generation, or the A/C motor share at 80 / 90 / 110 / 120 %) by name, as
:class:`Scenario` fields (the factors only: RLGC's files also hand-edit some reactive loads)."""


def named_operating_point(name: str) -> dict:
    """The Scenario fields of an operating point: a name of :data:`OPERATING_POINTS` or
    ``KIND:SCALE`` (``4load:1.15``, ``allload:0.85``, ``acperc:1.3``)."""
    if isinstance(name, str) and name in OPERATING_POINTS:
        return OPERATING_POINTS[name]
    kind, sep, scale = str(name).partition(":")
    try:
        return operating_point(kind, float(scale)) if sep else _unknown_point(name)
    except ValueError as err:
        raise EnvError(f"operating point {name!r}: {err}") from None


def _unknown_point(name) -> dict:
    raise ValueError(f"not a known operating point; use one of {', '.join(OPERATING_POINTS)} or KIND:SCALE "
                     "(kind 4load, allload or acperc)")


def with_points(scenarios, points) -> tuple[Scenario, ...]:
    """Every scenario at every named operating point (point-major)."""
    return tuple(dataclasses.replace(s, **named_operating_point(p)) for p in points for s in scenarios)


TRAIN_OPERATING_POINTS = with_points(TRAIN, OPERATING_POINTS)
"""The 7 training cases at each of the 13 operating points (91 episodes)."""

TRAIN_ROBUST = with_points(
    tuple(dataclasses.replace(s, fault_start=start) for s in TRAIN[:-1] for start in (1.0, 1.02, 1.04)) + TRAIN[-1:],
    ("base", "4load:1.03", "4load_acperc120"))
"""The training faults started at 1.0, 1.02 and 1.04 s (so that decisions also see the fault on),
with the no-fault episode, at the base point, 3 % more load at the four load buses and 20 % more
A/C motor share (57 episodes; ``configs/ieee39_robust.toml``)."""

FIDVR_BUSES = (3, 4, 5, 6, 7, 8, 10, 11, 13, 14, 15, 16, 17, 504, 507, 508)
"""Buses of ``ieee39_gridpack`` whose 0.05-0.1 s faults stall motors so that, without shedding, the
voltage misses the envelope (bus 18 does from 0.08 s on); a fault elsewhere recovers unaided."""

TRAIN_WIDE = with_points(
    tuple(Scenario(bus, start, duration) for bus in (4, 15) for duration in (0.05, 0.08) for start in (1.0, 1.02, 1.04))
    + tuple(Scenario(bus, start, duration) for bus in (10, 13, 507) for duration in (0.05, 0.08, 0.1)
            for start in (1.0, 1.02, 1.04))
    + tuple(Scenario(21, start, duration) for duration in (0.05, 0.08) for start in (1.0, 1.04))
    + tuple(Scenario(bus, start, duration) for bus in (1, 12, 22, 25, 29, 33, 36) for duration in (0.05, 0.1)
            for start in (1.0, 1.04))
    + (Scenario(),), ("base", "4load:1.03", "4load_acperc120"))
"""Faults for policies meant for faults never seen: five buses whose faults stall motors (the paper's
4 and 15 at its 0.05 / 0.08 s; 10, 13, 507 at 0.05 / 0.08 / 0.1 s) started at 1.0 / 1.02 / 1.04 s,
eight whose faults recover unaided (the paper's 21 at 0.05 / 0.08 s; 1, 12, 22, 25, 29, 33, 36 at
0.05 / 0.1 s) started at 1.0 / 1.04 s, and no fault, each at three operating points (base, +3 % load
at the four load buses, +20 % A/C motor share): 216 scenarios, none of them in :data:`UNSEEN` or
:data:`VALIDATE`. Meant to be sampled (``agent.env_seeds = "iteration"``), not played whole."""

VALIDATE = tuple(Scenario(bus, start, duration) for bus in (11, 508, 19, 20, 23, 28, 32, 35, 518)
                 for duration, start in ((0.05, 1.0), (0.1, 1.03)))
"""Faults to choose settings on, at buses neither in :data:`TRAIN_WIDE` nor in :data:`UNSEEN`: two
that stall motors (11, 508) and seven that do not, 0.05 s at 1.0 s and 0.1 s at 1.03 s (18)."""


def _holdout(n: int = 30, seed: int = 20261221) -> tuple[Scenario, ...]:
    rng = np.random.default_rng(seed)
    buses = (*range(1, 40), 504, 507, 508, 518)
    return tuple(Scenario(int(rng.choice(buses)), 1.0 + 0.005 * int(rng.integers(11)), 0.005 * int(rng.integers(6, 25)))
                 for _ in range(n))


HOLDOUT = _holdout()
"""30 faults drawn at random (fixed seed): any bus, 0.03-0.12 s, started at 1.0-1.05 s. Not used to
choose anything: reported once a config is chosen."""

SETS = {"train": TRAIN, "unseen": UNSEEN, "train-operating-points": TRAIN_OPERATING_POINTS,
        "unseen-operating-points": with_points(UNSEEN, OPERATING_POINTS), "train-robust": TRAIN_ROBUST,
        "train-wide": TRAIN_WIDE, "validate": VALIDATE, "holdout": HOLDOUT}
COLUMNS = ("fault_bus", "fault_duration", "fault_start", "operating_point")


def point_name(s: Scenario) -> str:
    """The name of a scenario's operating point (``base``, an RLGC name, or its description)."""
    op = s.operating_point
    for name, fields in OPERATING_POINTS.items():
        if Scenario(**fields).operating_point == op:
            return name
    return op.describe()


Check = Callable[[Scenario, str], Scenario]
"""Checks one scenario (the env's: times on its grid, the bus in its case), naming where it comes from."""


def scenario_set(spec: str | Path | Sequence, check: Check | None = None,
                 sets: Mapping[str, Sequence[Scenario]] = SETS) -> tuple[Scenario, ...]:
    """A named set of ``sets`` (the 39-bus study's ``train``, ``unseen``, .. by default), a CSV file, or a
    list of scenarios / mappings with ``fault_bus``, ``fault_duration`` and optionally ``fault_start``
    (a missing or null bus: no fault); each scenario passed through ``check`` with its place (set and
    index, file and line)."""
    if isinstance(spec, (str, Path)) and str(spec) in sets:
        out = tuple(check(s, f"set '{spec}', scenario {i}") if check else s for i, s in enumerate(sets[str(spec)]))
    elif isinstance(spec, (str, Path)):
        out = read_scenarios(spec, check, sets)
    else:
        out = tuple(_scenario(item, f"scenario {i}", check) for i, item in enumerate(spec))
    if not out:
        raise EnvError(f"scenarios {cut(repr(spec))}: no scenario in it")
    return out


def read_scenarios(path: str | Path, check: Check | None = None, sets: Mapping = SETS) -> tuple[Scenario, ...]:
    """Scenarios from a CSV file with a ``fault_bus,fault_duration[,fault_start][,operating_point]``
    header (any order after the first two).

    An empty ``fault_bus`` is the no-fault episode, an empty ``operating_point`` the case's own
    (see :func:`named_operating_point`). Errors name the file and line.
    """
    path = Path(path)
    names = ", ".join(sets)
    if not path.is_file():
        what = "is a directory" if path.is_dir() else "not a regular file" if path.exists() else "not found"
        raise EnvError(f"scenario file {path}: {what} (or use a named set: {names})")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise EnvError(f"scenario file {path}: cannot read it as text ({err})") from None
    rows = list(csv.reader(text.splitlines()))
    if not rows or [c.strip() for c in rows[0]][:2] != list(COLUMNS[:2]):
        raise EnvError(f"{path}:1: expected the header 'fault_bus,fault_duration[,fault_start][,operating_point]'")
    header = [c.strip() for c in rows[0]]
    unknown = set(header) - set(COLUMNS)
    if unknown:
        raise EnvError(f"{path}:1: unknown column(s) {', '.join(sorted(unknown))}; columns are {', '.join(COLUMNS)}")
    out = []
    for line, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        if len(row) != len(header):
            raise EnvError(f"{path}:{line}: {len(row)} values for the {len(header)} columns {', '.join(header)}")
        out.append(_scenario(dict(zip(header, (c.strip() for c in row))), f"{path}:{line}", check))
    if not out:
        raise EnvError(f"{path}: no scenarios after the header")
    return tuple(out)


def _scenario(item, where: str, check: Check | None = None) -> Scenario:
    """One scenario from a Scenario or a mapping of (string or number) fields, checked."""
    s = parse_scenario(item, where)
    return check(s, where) if check else s


def parse_scenario(item, where: str) -> Scenario:
    """A Scenario, or one from a mapping of (string or number) fields (:data:`COLUMNS`); an
    EnvError naming ``where`` for a bad one."""
    if isinstance(item, Scenario):
        return check_scenario(item, where)
    if not isinstance(item, dict):
        raise EnvError(f"{where}: expected a table with {', '.join(COLUMNS)}, got {item!r}")
    unknown = set(item) - set(COLUMNS)
    if unknown:
        raise EnvError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}; keys are {', '.join(COLUMNS)}")
    bus = item.get("fault_bus")
    try:
        bus = None if bus in (None, "") else _integer(bus)
        duration = float(_given(item.get("fault_duration"), 0.0))
        start = float(_given(item.get("fault_start"), 1.0))
    except (TypeError, ValueError):
        raise EnvError(f"{where}: fault_bus must be a bus number and fault_duration / fault_start numbers, "
                       f"got {item!r}") from None
    if (bus is None) != (duration == 0):
        raise EnvError(f"{where}: fault_bus {bus} with fault_duration {duration:g}: a fault needs both (> 0 s); "
                       "a no-fault episode leaves both empty")
    try:
        point = named_operating_point(item.get("operating_point") or "base")
    except EnvError as err:
        raise EnvError(f"{where}: {err}") from None
    return check_scenario(Scenario(bus, start, duration, **point), where)


def _given(value, default):
    """``value``, or ``default`` for a missing one (None, or an empty CSV cell)."""
    return default if value is None or value == "" else value


def _integer(value) -> int:
    number = float(value)
    if not number.is_integer():
        raise ValueError(value)
    return int(number)


def check_scenario(s: Scenario, where: str) -> Scenario:
    """``s`` itself if its times are finite and non-negative."""
    for name in ("fault_duration", "fault_start"):
        value = getattr(s, name)
        if not (math.isfinite(value) and value >= 0):
            raise EnvError(f"{where}: {name} = {value} must be a finite number >= 0")
    return s


def parse_fault(spec: str) -> tuple[int, float]:
    """``BUS:SECONDS`` (``--recovery``) as ``(bus, seconds)``: a bus number >= 1 and a finite fault
    duration >= 0; :class:`ConfigError` otherwise."""
    bus, sep, seconds = str(spec).partition(":")
    try:
        parsed = int(bus), float(seconds)
    except ValueError:
        parsed = None
    if not sep or parsed is None or parsed[0] < 1 or not (math.isfinite(parsed[1]) and parsed[1] >= 0):
        raise ConfigError(f"--recovery {cut(repr(spec))}: expected BUS:SECONDS (a bus number and a fault "
                          "duration >= 0 in seconds), e.g. 15:0.1")
    return parsed

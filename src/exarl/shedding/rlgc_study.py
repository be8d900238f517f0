"""RLGC's load-shedding study format, read against the case built from the study's PSS/E files.

RLGC (RLGC-Project/RLGC) describes a study in a JSON file (``IEEE300_RL_loadShedding_zone1_
continuous.json`` and its kin, format version 2) beside its PSS/E case; :func:`read_rlgc_study`
reads one -- a file, or the same keys as a mapping -- into a :class:`~exarl.shedding.study.Study`,
resolving zones and bus names the way RLGC's environment does (its ``PowerDynSimEnvDef`` and
InterPSS bean ``ReinforcementLearningConfigBean``):

* observed: the in-service buses of the case's own network (not the buses a composite load's
  equivalent adds) in the zones of ``observationScopeAry`` whose base voltage is at least
  ``observationVoltThreshold`` (volts), or the buses named there (``"Bus12"``) with scope
  ``"Bus"``; RLGC observes |V| only (``observationStateTypes`` ``["voltageMag"]``), with the load
  status of the shed buses in every sample if ``includeActionStatusInObservations`` (RLGC's
  observation is ``historyObservationSize`` rows of that many values each);
* shed: the buses of ``actionScopeAry`` -- ``"Bus1_loadBus"`` is the load bus of bus 1's
  composite load (InterPSS's name for it), which exarl sheds through bus 1 -- or, with scope
  ``"Zone"``, every bus of those zones at ``actionVoltThreshold`` (volts) or more whose load
  is at least ``actionPowerMWThreshold`` (a composite's parts counted at its bus); each with
  its ``actionValueRanges`` entry (the last one repeated for the rest, as RLGC's bean does);
* faults: ``faultBusCandidates`` x ``faultStartTimeCandidates`` x ``faultDurationCandidates``,
  also the study's ``train`` scenario set;
* reward: ``observationWeight``, ``actionPenalty``, ``invalidActionPenalty``,
  ``preFaultActionPenalty``, ``unstableReward`` when the voltages are not back at
  ``minVoltRecoveryLevel`` pu ``maxVoltRecoveryTime`` s after clearing (RLGC's pre-fault rule,
  :data:`~exarl.shedding.study.REWARD_KINDS`).

exarl reads four keys of its own, so that a file can say what RLGC's does not (RLGC's values by
default): ``sampleTimeInSec`` (seconds between observation samples; default ``envStepTimeInSec``),
``totalSimuTimeSec`` and ``simuTimeStepSec`` (episode length and integration step, the names of
RLGC's dynamic-simulation config; 10 s and 5 ms), ``rewardKind`` (``"rlgc"`` or ``"hadrec"``).

On IEEE 300 with composite loads in every zone, the zone rule gives 108 buses where the
all-zones file's 46 ranges suggest RLGC shed at 46: InterPSS keeps part of a composite's load
at its transmission bus in a way we have not pinned down; studies by bus list (the zone-1
files) are exact. RLGC's files are JSON with trailing commas; those are read. ``actionLevels`` (the discrete
action space's levels) and ``studyCaseFolder`` (a path on RLGC's machine) are read and not used;
any other key, an unsupported state, action or scope type, a discrete action space, a bus or
zone the case lacks is a :class:`~exarl.errors.EnvError` naming the file and key.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from exarl.errors import EnvError, did_you_mean
from exarl.grid.case import Case
from exarl.shedding.study import Study

__all__ = ["read_rlgc_study"]

#: Keys of RLGC's version-2 study files that exarl reads, then exarl's own.
_KEYS = ("version", "environmentName", "studyCaseFolder", "observationStateTypes", "observationScopeType",
         "observationScopeAry", "observationVoltThreshold", "historyObservationSize", "actionTypes", "actionScopeType",
         "actionScopeAry", "actionVoltThreshold", "actionPowerMWThreshold", "envStepTimeInSec", "actionLevels",
         "unstableReward", "actionPenalty", "invalidActionPenalty", "preFaultActionPenalty", "observationWeight",
         "includeActionStatusInObservations", "minVoltRecoveryLevel", "maxVoltRecoveryTime", "faultBusCandidates",
         "faultStartTimeCandidates", "faultDurationCandidates", "actionSpaceType", "actionValueRanges",
         "sampleTimeInSec", "totalSimuTimeSec", "simuTimeStepSec", "rewardKind")
_REQUIRED = ("observationScopeType", "observationScopeAry", "actionScopeType", "actionScopeAry", "envStepTimeInSec",
             "faultBusCandidates", "faultStartTimeCandidates", "faultDurationCandidates", "actionValueRanges")


def read_rlgc_study(source: str | os.PathLike | Mapping, case: Case, name: str | None = None) -> Study:
    """The study of RLGC's JSON file ``source`` (or of its keys as a mapping) on ``case`` (built
    from the study's PSS/E files); named ``name`` (default: the file's stem)."""
    if isinstance(source, Mapping):
        d, where = dict(source), name or "study"
    else:
        d, where = _read_json(Path(source)), str(source)
    unknown = [k for k in d if k not in _KEYS]
    if unknown:
        raise EnvError(f"{where}: unknown key '{unknown[0]}'{did_you_mean(unknown[0], _KEYS)}")
    missing = [k for k in _REQUIRED if k not in d]
    if missing:
        raise EnvError(f"{where}: missing key '{missing[0]}'")
    get = _Getter(d, where)
    if d.get("version", 2) != 2:
        raise EnvError(f"{where}: version {d['version']!r}: exarl reads RLGC's version-2 study files")
    for key, allowed in (("observationStateTypes", ["voltageMag"]), ("actionTypes", ["LoadShed"])):
        if d.get(key, allowed) != allowed:
            raise EnvError(f"{where}: {key} = {d[key]!r}: exarl's load-shedding study supports {allowed} only")
    if d.get("actionSpaceType", "continuous") != "continuous":
        raise EnvError(f"{where}: actionSpaceType = {d['actionSpaceType']!r}: only 'continuous' is supported")
    own = _own_buses(case)
    shed = _shed(case, own, get, where)
    ranges = get.ranges("actionValueRanges", len(shed))
    step = get.positive("envStepTimeInSec")
    study = Study(
        name=name or Path(where).stem, observed=_observed(case, own, get, where), shed_buses=shed,
        action_low=tuple(r[0] for r in ranges), action_high=tuple(r[1] for r in ranges),
        observe_load_status=get.flag("includeActionStatusInObservations"),
        history=get.integer("historyObservationSize", 1), control_interval=step,
        sample_interval=get.number("sampleTimeInSec", step), t_end=get.number("totalSimuTimeSec", 10.0),
        dt=get.number("simuTimeStepSec", 0.005),
        fault_buses=tuple(_bus(case, n, "faultBusCandidates", where) for n in get.strings("faultBusCandidates")),
        fault_starts=get.numbers("faultStartTimeCandidates", 0.0),
        fault_durations=get.numbers("faultDurationCandidates", 0.0),
        reward_kind=get.choice("rewardKind", ("rlgc", "hadrec"), "rlgc"),
        c1=get.number("observationWeight", 0.0), c2=get.number("actionPenalty", 0.0),
        c3=get.number("invalidActionPenalty", 0.0), prefault_penalty=get.number("preFaultActionPenalty", 0.0),
        unstable_penalty=-get.number("unstableReward", -10000.0),
        hard_limit_v=get.number("minVoltRecoveryLevel", 0.9), hard_limit_s=get.number("maxVoltRecoveryTime", 5.0))
    return dataclasses.replace(study, sets={"train": study.candidates()})


def _read_json(path: Path) -> dict:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise EnvError(f"{path}: cannot read the study file: {e}") from None
    try:
        d = json.loads(re.sub(r",(\s*[}\]])", r"\1", text))
    except json.JSONDecodeError as e:
        raise EnvError(f"{path}:{e.lineno}: not a JSON study file: {e.msg}") from None
    if not isinstance(d, dict):
        raise EnvError(f"{path}: a study file holds one JSON object, not {type(d).__name__}")
    return d


def _own_buses(case: Case) -> np.ndarray:
    """(n_bus,) bool: the buses of the case's own network (not a composite load's equivalent)."""
    own = np.ones(case.n_bus, bool)
    for c in case.provenance.get("composite_loads", ()):
        own[[case.bus_index(c["low_bus"]), case.bus_index(c["load_bus"])]] = False
    return own


def _in_zones(case: Case, zones: list[str], key: str, where: str) -> np.ndarray:
    if case.bus_zone is None:
        raise EnvError(f"{where}: {key} selects zones, and case '{case.name}' has none (zones come from a PSS/E "
                       f"raw file)")
    wanted = []
    for z in zones:
        try:
            wanted.append(int(z))
        except ValueError:
            raise EnvError(f"{where}: {key}: zone {z!r} is not a zone number") from None
    absent = sorted(set(wanted) - set(case.bus_zone.tolist()))
    if absent:
        raise EnvError(f"{where}: {key}: case '{case.name}' has no zone {absent[0]}")
    return np.isin(case.bus_zone, wanted)


def _observed(case: Case, own: np.ndarray, get, where: str) -> tuple[int, ...]:
    scope, names = get.choice("observationScopeType", ("Zone", "Bus")), get.strings("observationScopeAry")
    if scope == "Bus":
        return tuple(_bus(case, n, "observationScopeAry", where) for n in names)
    threshold_kv = get.number("observationVoltThreshold", 1.0) / 1000.0
    sel = own & _in_zones(case, names, "observationScopeAry", where) & (case.bus_base_kv >= threshold_kv)
    if not sel.any():
        raise EnvError(f"{where}: observationScopeAry: no bus of zones {names} has a base voltage of "
                       f"{threshold_kv:g} kV or more")
    return tuple(int(b) for b in case.bus_numbers[sel])


def _shed(case: Case, own: np.ndarray, get, where: str) -> tuple[int, ...]:
    scope, names = get.choice("actionScopeType", ("Zone", "Bus")), get.strings("actionScopeAry")
    if scope == "Bus":
        composite = {c["bus"] for c in case.provenance.get("composite_loads", ())}
        out = []
        for n in names:
            bus = _bus(case, n.removesuffix("_loadBus"), "actionScopeAry", where)
            if n.endswith("_loadBus") and bus not in composite:
                raise EnvError(f"{where}: actionScopeAry: {n!r}: bus {bus} has no composite load (CMLDBLU2)")
            out.append(bus)
        return tuple(out)
    ld = case.loads
    p_mw = np.bincount(ld.bus[ld.status], weights=ld.p[ld.status], minlength=case.n_bus) * case.base_mva
    parts = {c["load_bus"]: c["bus"] for c in case.provenance.get("composite_loads", ())}
    for load_bus, bus in parts.items():                       # a composite's parts count at its bus
        p_mw[case.bus_index(bus)] += p_mw[case.bus_index(load_bus)]
    threshold_kv = get.number("actionVoltThreshold", 0.0) / 1000.0
    sel = (own & _in_zones(case, names, "actionScopeAry", where) & (case.bus_base_kv >= threshold_kv)
           & (p_mw >= get.number("actionPowerMWThreshold", 0.0)) & (p_mw > 0))
    return tuple(int(b) for b in case.bus_numbers[sel])


def _bus(case: Case, name: str, key: str, where: str) -> int:
    """The bus number of RLGC's bus name ``"Bus12"``."""
    m = re.fullmatch(r"Bus(\d+)", name)
    if m is None:
        raise EnvError(f"{where}: {key}: {name!r} is not a bus name ('Bus<number>')")
    try:
        case.bus_index(int(m.group(1)))
    except KeyError:
        raise EnvError(f"{where}: {key}: case '{case.name}' has no bus {m.group(1)}") from None
    return int(m.group(1))


class _Getter:
    """Typed reads of the study's keys, each error naming the file and key."""

    def __init__(self, d: dict, where: str):
        self.d, self.where = d, where

    def _fail(self, key: str, what: str):
        return EnvError(f"{self.where}: {key} = {self.d.get(key)!r} must be {what}")

    def number(self, key: str, default: float) -> float:
        v = self.d.get(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            raise self._fail(key, "a finite number")
        return float(v)

    def positive(self, key: str) -> float:
        v = self.number(key, 0.0)
        if v <= 0:
            raise self._fail(key, "a number > 0")
        return v

    def integer(self, key: str, default: int) -> int:
        v = self.d.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise self._fail(key, "an integer >= 1")
        return v

    def flag(self, key: str) -> bool:
        v = self.d.get(key, False)
        if not isinstance(v, bool):
            raise self._fail(key, "true or false")
        return v

    def choice(self, key: str, allowed: tuple[str, ...], default: str | None = None) -> str:
        v = self.d.get(key, default)
        if v not in allowed:
            raise self._fail(key, f"one of {', '.join(allowed)}")
        return v

    def strings(self, key: str) -> list[str]:
        v = self.d.get(key)
        if not isinstance(v, list) or not v or not all(isinstance(s, str) for s in v):
            raise self._fail(key, "a non-empty list of names")
        return v

    def numbers(self, key: str, low: float) -> tuple[float, ...]:
        v = self.d.get(key)
        if (not isinstance(v, list) or not v or any(isinstance(x, bool) or not isinstance(x, (int, float))
                                                    or not np.isfinite(x) or x < low for x in v)):
            raise self._fail(key, f"a non-empty list of finite numbers >= {low:g}")
        return tuple(float(x) for x in v)

    def ranges(self, key: str, n: int) -> list[tuple[float, float]]:
        """``n`` ``[low, high]`` pairs with low < high <= 0; the last given repeated for the rest."""
        v = self.d.get(key)
        ok = isinstance(v, list) and 0 < len(v) <= n and all(
            isinstance(r, list) and len(r) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                        and np.isfinite(x) for x in r) and r[0] < r[1] <= 0 for r in v)
        if not ok:
            raise self._fail(key, f"1 to {n} pairs [low, high] with low < high <= 0 (one per shed bus)")
        pairs = [(float(r[0]), float(r[1])) for r in v]
        return pairs + [pairs[-1]] * (n - len(pairs))

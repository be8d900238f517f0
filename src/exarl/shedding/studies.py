"""The built-in load-shedding studies, and which study runs on which case.

* ``ieee39``: the EXARL-PARS paper's IEEE 39-bus study (§3.2, HADREC's settings), written out as a
  :class:`~exarl.shedding.study.Study` (:data:`IEEE39`) on the built-in case ``ieee39_gridpack``.
* ``ieee300``: RLGC's and Huang et al.'s IEEE 300-bus zone-1 FIDVR study
  (``IEEE300_RL_loadShedding_zone1_continuous.json``): |V| of the zone-1 buses at 60 kV or more
  and the load status of the 20 shed buses, 10 samples, one every 0.1-s step; composite loads
  shed in [-1, 0]; faults at buses 3, 5, 12 of 0 / 0.05 / 0.08 s at 1.0 s.
* ``ieee300_46``: its variant with 46 shed buses in [-0.2, 0], zones 1-3 observed, one sample
  (``..._moreActionBuses_testing.json``).

The IEEE 300 studies are RLGC-format descriptions (:data:`IEEE300`, :data:`IEEE300_46`: the
figures of RLGC's files), read by :func:`~exarl.shedding.rlgc_study.read_rlgc_study` as a user's
file is. exarl does not ship the IEEE 300 PSS/E files: ``case`` names RLGC's ``testData/IEEE300``
folder (or the raw file, with ``dyr``).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from exarl.errors import EnvError, cut, did_you_mean
from exarl.grid.case import Case
from exarl.grid.case_json import BUILTIN_CASES, load_case
from exarl.grid.case_psse import load_psse
from exarl.grid.errors import GridError
from exarl.grid.powerflow import PowerFlowResult, solve_power_flow
from exarl.grid.scenario import Scenario
from exarl.shedding import scenarios as sc
from exarl.shedding.rlgc_study import read_rlgc_study
from exarl.shedding.study import Study

IEEE39 = Study(
    name="ieee39", observed=(504, 507, 508, 518), shed_buses=(504, 507, 518), action_low=(-0.2,) * 3,
    action_high=(0.0,) * 3, observe_load_status=True, history=1, control_interval=0.1, sample_interval=0.02,
    t_end=8.0, fault_buses=(4, 15, 21), fault_starts=(1.0,), fault_durations=(0.0, 0.05, 0.08),
    reward_kind="hadrec", c1=260.0, c2=150.0, c3=3.0, prefault_penalty=100.0, unstable_penalty=1000.0,
    hard_limit_v=0.95, hard_limit_s=4.0, sets=sc.SETS)
"""The paper's study: |V| at 504, 507, 508, 518 and the load left at the three A/C-motor buses
504, 507, 518, sampled every 0.02 s; up to 20 % of their initial load shed per 0.1-s step; Eq. 1
(c1 = 260, c2 = 150, c3 = 3, pre-fault 100 per bus, M = 1000 below 0.95 pu 4 s after clearing)."""

_RLGC_REWARD = {"unstableReward": -10000, "actionPenalty": 150.0, "invalidActionPenalty": 3.0,
                "preFaultActionPenalty": 100, "observationWeight": 30.0, "minVoltRecoveryLevel": 0.90,
                "maxVoltRecoveryTime": 5.0}

IEEE300 = {
    "observationScopeType": "Zone", "observationScopeAry": ["1"], "observationVoltThreshold": 60000.0,
    "historyObservationSize": 10, "includeActionStatusInObservations": True,
    "actionScopeType": "Bus",
    "actionScopeAry": [f"Bus{b}_loadBus" for b in (1, 2, 5, 6, 8, 9, 10, 11, 13, 14, 15, 17, 20, 21, 22, 27, 33,
                                                     37, 94, 319)],
    "actionValueRanges": [[-1.0, 0.0]], "envStepTimeInSec": 0.1,
    "faultBusCandidates": ["Bus3", "Bus5", "Bus12"], "faultStartTimeCandidates": [1.0],
    "faultDurationCandidates": [0.0, 0.05, 0.08], **_RLGC_REWARD}
"""RLGC's zone-1 study in its own format (the figures of ``IEEE300_RL_loadShedding_zone1_continuous.json``)."""

IEEE300_46 = {
    **IEEE300, "observationScopeAry": ["1", "2", "3"], "historyObservationSize": 1,
    "actionScopeAry": [f"Bus{b}_loadBus" for b in (20, 17, 5, 61, 73, 59, 76, 44, 14, 38, 10, 526, 15, 6, 71, 319,
                                                     108, 1190, 57, 9, 49, 1, 41, 37, 99, 11, 22, 102, 21, 77, 63, 27,
                                                     53, 98, 90, 110, 52, 94, 8, 13, 47, 72, 2, 70, 33, 562)],
    "actionValueRanges": [[-0.2, 0.0]], "faultBusCandidates": ["Bus23"], "faultDurationCandidates": [0.08]}
"""The 46-bus variant (``..._LSTM_new_morefaultbuses_moreActionBuses_testing.json``)."""

IEEE300_FILES = ("IEEE300Bus_modified_noHVDC_v2.raw", "IEEE300_dyn_cmld_zone1.dyr")
"""The PSS/E files of both IEEE 300 studies, in RLGC's ``testData/IEEE300``."""

IEEE300_UNSEEN = sc.with_points(
    tuple(Scenario(bus, 1.0, 0.1) for bus in (3, 5, 12))
    + tuple(Scenario(bus, 1.0, duration) for bus in (1, 2, 4, 7, 9, 15, 17, 21) for duration in (0.03, 0.1)),
    ("base", "allload:0.95", "allload:1.05"))
"""Faults the IEEE 300 studies never train on: 0.1-s faults at the training buses, 0.03- and 0.1-s
faults at eight other zone-1 buses, each at the case's operating point and with every load and
generator at 95 % and 105 % (57 episodes)."""



@dataclass(frozen=True)
class Builtin:
    """A built-in study: its description, and where its case comes from."""

    description: Study | Mapping
    """The study itself, or its RLGC-format description (read against the case)."""
    case: str | None = None
    """The default case (a built-in case name)."""
    files: tuple[str, str] | None = None
    """The PSS/E raw and dyr files in a folder given as the case."""
    sets: Mapping = field(default_factory=dict)
    """Named scenario sets beyond the description's ``train``."""


BUILTIN_STUDIES = {
    "ieee39": Builtin(IEEE39, case="ieee39_gridpack"),
    "ieee300": Builtin(IEEE300, files=IEEE300_FILES, sets={"unseen": IEEE300_UNSEEN}),
    "ieee300_46": Builtin(IEEE300_46, files=IEEE300_FILES, sets={"unseen": IEEE300_UNSEEN}),
}


def study_on_case(study="ieee39", case=None, dyr=None) -> tuple[Study, Case, PowerFlowResult]:
    """The study ``study`` names or describes (a name of :data:`BUILTIN_STUDIES`, a study file in RLGC's
    format, or such a mapping), the case it runs on and that case's power flow.

    ``case``: a built-in case name, an exarl JSON case, a PSS/E raw file (with ``dyr``), or a folder
    holding a built-in study's PSS/E files (RLGC's ``testData/IEEE300``); by default the study's own.
    """
    if isinstance(study, str) and study in BUILTIN_STUDIES:
        builtin, name = BUILTIN_STUDIES[study], study
    elif isinstance(study, Mapping):
        builtin, name = Builtin(study), "study"
    elif isinstance(study, (str, os.PathLike)) and Path(study).is_file():
        builtin, name = Builtin(study), Path(study).stem
    else:
        hint = did_you_mean(study, BUILTIN_STUDIES) if isinstance(study, str) else ""
        what = ("a directory" if isinstance(study, (str, os.PathLike)) and Path(study).is_dir()
                else "no such file")
        raise EnvError(f"study = {cut(repr(study))}{hint} must be one of {', '.join(BUILTIN_STUDIES)} or an RLGC "
                       f"study file ({what})")
    if case is not None and builtin.files and Path(case).is_dir():
        case, dyr = (str(Path(case) / f) for f in builtin.files)
    case = case or builtin.case
    if case is None:
        where = "; for IEEE 300: RLGC's testData/IEEE300 folder (exarl does not ship it)" if builtin.files else ""
        raise EnvError(f"study = {cut(repr(study))} needs case: a PSS/E raw file (with dyr), a built-in case or an "
                       f"exarl JSON case{where}")
    grid, flow = _case(str(case), None if dyr is None else str(dyr))
    if isinstance(builtin.description, Study):
        return builtin.description, grid, flow
    read = read_rlgc_study(builtin.description, grid, name=name)
    return dataclasses.replace(read, sets={**read.sets, **builtin.sets}), grid, flow


@lru_cache(maxsize=8)
def _case(case: str, dyr: str | None) -> tuple[Case, PowerFlowResult]:
    """The case (cached: the IEEE 300 one takes seconds to read) and its power flow."""
    if dyr is not None and not case.lower().endswith(".raw"):
        raise EnvError(f"dyr = {cut(repr(dyr))} goes with a PSS/E raw case, not case = {cut(repr(case))}")
    try:
        grid = load_psse(case, dyr) if case.lower().endswith(".raw") else load_case(case)
        return grid, solve_power_flow(grid)
    except (GridError, OSError, KeyError, ValueError) as err:
        hint = "" if case.lower().endswith((".raw", ".json")) else f" (built-in cases: {', '.join(BUILTIN_CASES)})"
        raise EnvError(f"case={case!r}: {cut(str(err), 200)}{hint}") from None

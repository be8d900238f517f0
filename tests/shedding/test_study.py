"""RLGC's study files read against the case built from their PSS/E files."""

from __future__ import annotations

import json
import warnings

import pytest

from exarl.errors import EnvError
from exarl.shedding.rlgc_study import read_rlgc_study


@pytest.fixture(scope="module")
def ieee300():
    from pathlib import Path

    from exarl.grid.case_psse import load_psse

    folder = Path(__file__).resolve().parents[3] / "shared" / "reference" / "large" / "rlgc" / "testData" / "IEEE300"
    if not folder.is_dir():
        pytest.skip(f"{folder} not present")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return folder, load_psse(folder / "IEEE300Bus_modified_noHVDC_v2.raw", folder / "IEEE300_dyn_cmld_zone1.dyr")


def test_zone1_study(ieee300):
    """RLGC's zone-1 FIDVR study: |V| of the 108 zone-1 buses at 60 kV or more (RLGC's rule,
    ``getBaseVoltage() >= observationVoltThreshold``; zone 1 has 193 buses in all), 10 samples,
    and the load status of its 20 composite-load buses, each shed in [-1, 0]."""
    folder, case = ieee300
    s = read_rlgc_study(folder / "json" / "IEEE300_RL_loadShedding_zone1_continuous.json", case)
    assert len(s.observed) == 108 and s.history == 10 and s.observe_load_status
    assert s.shed_buses[:3] == (1, 2, 5) and len(s.shed_buses) == 20 and s.shed_buses[-1] == 319
    assert set(s.action_low) == {-1.0} and set(s.action_high) == {0.0}
    assert (s.fault_buses, s.fault_starts, s.fault_durations) == ((3, 5, 12), (1.0,), (0.0, 0.05, 0.08))
    assert (s.unstable_penalty, s.c2, s.c3, s.prefault_penalty, s.c1) == (10000.0, 150.0, 3.0, 100.0, 30.0)
    assert (s.hard_limit_v, s.hard_limit_s, s.control_interval, s.sample_interval) == (0.9, 5.0, 0.1, 0.1)
    assert s.reward_kind == "rlgc" and (s.t_end, s.dt) == (10.0, 0.005)       # RLGC's dynamic-simulation config
    assert s.observation_size == (108 + 20) * 10                        # RLGC: history rows of |V| and status each
    assert len(s.sets["train"]) == 9
    composite_buses = {c["load_bus"] for c in case.provenance["composite_loads"]}
    assert not composite_buses & set(s.observed)                       # the equivalents' buses are not observed


def test_46_bus_variant(ieee300):
    folder, case = ieee300
    s = read_rlgc_study(folder / "json" / "IEEE300_RL_loadShedding_zone1_continuous_LSTM_new_morefaultbuses_"
                                         "moreActionBuses_testing.json", case)
    assert len(s.shed_buses) == 46 and set(s.action_low) == {-0.2} and s.history == 1
    assert len(s.observed) > 108 and s.fault_buses == (23,)


def _study(tmp_path, ieee300, **change):
    folder, case = ieee300
    d = json.loads((folder / "json" / "IEEE300_RL_loadShedding_zone1_continuous.json").read_text())
    for k, v in change.items():
        if v is None:
            d.pop(k)
        else:
            d[k] = v
    p = tmp_path / "study.json"
    p.write_text(json.dumps(d))
    return read_rlgc_study(p, case)


@pytest.mark.parametrize("change,match", [
    ({"observationVoltThresold": 1.0}, "unknown key 'observationVoltThresold'.*'observationVoltThreshold'"),
    ({"actionSpaceType": "discrete"}, "only 'continuous'"),
    ({"actionScopeAry": ["Bus3_loadBus"]}, "bus 3 has no composite load"),
    ({"actionScopeAry": ["Bus99999"]}, "has no bus 99999"),
    ({"observationScopeAry": ["7"]}, "has no zone 7"),
    ({"actionValueRanges": [[0.0, -1.0]]}, "pairs \\[low, high\\] with low < high <= 0"),
    ({"actionValueRanges": [[-1.0, 0.0]] * 21}, "1 to 20 pairs"),
    ({"faultBusCandidates": ["3"]}, "'3' is not a bus name"),
    ({"faultDurationCandidates": [-0.1]}, "finite numbers >= 0"),
    ({"historyObservationSize": 0}, "an integer >= 1"),
    ({"observationStateTypes": ["frequency"]}, "supports \\['voltageMag'\\] only"),
    ({"faultBusCandidates": None}, "missing key 'faultBusCandidates'"),
    ({"envStepTimeInSec": float("nan")}, "finite number"),
], ids=lambda x: next(iter(x)) if isinstance(x, dict) else None)
def test_bad_study_files_name_the_key(tmp_path, ieee300, change, match):
    with pytest.raises(EnvError, match=match) as e:
        _study(tmp_path, ieee300, **change)
    assert "study.json" in str(e.value)


@pytest.mark.parametrize("text,match", [
    ("{\"version\": 2,", "study.json:1: not a JSON study file"),
    ("[1, 2]", "one JSON object, not list"),
    ("", "not a JSON study file"),
])
def test_damaged_study_files(tmp_path, ieee300, text, match):
    p = tmp_path / "study.json"
    p.write_text(text)
    with pytest.raises(EnvError, match=match):
        read_rlgc_study(p, ieee300[1])


def test_unreadable_study_file(tmp_path, ieee300):
    with pytest.raises(EnvError, match="cannot read the study file"):
        read_rlgc_study(tmp_path, ieee300[1])                          # a directory
    with pytest.raises(EnvError, match="cannot read the study file"):
        read_rlgc_study(tmp_path / "missing.json", ieee300[1])

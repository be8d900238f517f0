"""A load-shedding study as data: what the policy observes and sheds, the faults it trains on, the
reward and its recovery criterion, the time grid.

A :class:`Study` holds bus numbers of one case. It comes from a description in RLGC's study
format (:mod:`exarl.shedding.rlgc_study`, a user's file or a built-in one) or is written out
(:data:`exarl.shedding.studies.IEEE39`). Its field names are the load-shedding env's argument
names: :func:`with_settings` applies such arguments on top of a study, :func:`check_study` checks
the result against the case, each error one line naming the argument.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from exarl.errors import EnvError, cut, did_you_mean
from exarl.grid.case import Case
from exarl.grid.scenario import Scenario

__all__ = ["Study", "REWARD_KINDS", "SETTINGS", "with_settings", "check_study"]

REWARD_KINDS = ("hadrec", "rlgc")
"""How a shed before the fault counts: ``hadrec`` (the EXARL-PARS paper's Eq. 1 as HADREC runs it):
it is carried out and each bus shed costs ``prefault_penalty``; ``rlgc`` (RLGC's InterPSS
environment): it is not carried out and costs ``prefault_penalty`` once per step."""


@dataclass(frozen=True)
class Study:
    """A load-shedding study on one case (bus numbers are the case's)."""

    name: str
    observed: tuple[int, ...]
    """Buses whose |V| (pu) the policy observes."""
    shed_buses: tuple[int, ...]
    """Buses whose load the policy sheds (a composite load's bus sheds its parts)."""
    action_low: tuple[float, ...]
    """Per shed bus the lowest action: minus the largest fraction of its initial load one step sheds."""
    action_high: tuple[float, ...]
    """Per shed bus the highest action (0: shed nothing)."""
    observe_load_status: bool
    """Whether each sample holds the remaining load fraction of the shed buses after the voltages."""
    history: int
    """Samples per observation (the last ones, oldest first)."""
    control_interval: float
    """Seconds between actions."""
    sample_interval: float
    """Seconds between observation samples."""
    t_end: float
    """Episode length (s of simulated time)."""
    fault_buses: tuple[int, ...]
    """Buses an episode's fault is drawn from (without a scenario list)."""
    fault_starts: tuple[float, ...]
    """Fault inception times (s) drawn from."""
    fault_durations: tuple[float, ...]
    """Fault durations (s) drawn from (0: no fault)."""
    reward_kind: str
    """One of :data:`REWARD_KINDS`."""
    c1: float
    """Weight of the voltage term: sum over observed buses of min(V - envelope, 0) (RLGC's observationWeight)."""
    c2: float
    """Cost per pu (100 MVA) of load shed (RLGC's actionPenalty)."""
    c3: float
    """Cost per bus an action sheds whose load is already gone (RLGC's invalidActionPenalty)."""
    prefault_penalty: float
    """Cost of shedding before the fault (see :data:`REWARD_KINDS`; RLGC's preFaultActionPenalty)."""
    unstable_penalty: float
    """M: the step's reward is -M when the recovery criterion fails (RLGC's unstableReward, negated)."""
    hard_limit_v: float
    """Recovery criterion: every observed bus at or above this voltage (pu) ..."""
    hard_limit_s: float
    """... from this long (s) after the fault is cleared."""
    hard_limit_ends: bool = True
    """Whether the -M ends the episode, or is charged once and the episode runs on under the other terms."""
    hard_limit_envelope: bool = False
    """Whether the -M also applies below the envelope's earlier levels (0.8 pu from 0.33 s, 0.9 pu from
    0.5 s after clearing)."""
    min_shed: float = 0.01
    """Sheds at or below this fraction are ignored (HADREC's 1 %)."""
    dt: float = 0.005
    """Integration step (s)."""
    operating_points: tuple[str, ...] = ("base",)
    """Operating points drawn from (:func:`exarl.shedding.scenarios.named_operating_point`)."""
    sets: Mapping[str, tuple[Scenario, ...]] = field(default_factory=dict, compare=False)
    """Named scenario sets (``train``, ``unseen``, ..) the env's ``scenarios`` argument may name."""

    @property
    def sample_size(self) -> int:
        """Values per observation sample: |V| of every observed bus, then the load status."""
        return len(self.observed) + (len(self.shed_buses) if self.observe_load_status else 0)

    @property
    def observation_size(self) -> int:
        return self.sample_size * self.history

    def candidates(self) -> tuple[Scenario, ...]:
        """Every fault of the candidates (bus x start x duration), RLGC's training set."""
        return tuple(Scenario(b, start, d) for b in self.fault_buses for start in self.fault_starts
                     for d in self.fault_durations)


SETTINGS = tuple(f.name for f in dataclasses.fields(Study) if f.name not in ("name", "sets")) + ("fault_start",)
"""What the env's keyword arguments may set (``fault_start``: one start, for ``fault_starts``)."""
_TUPLES = ("observed", "shed_buses", "action_low", "action_high", "fault_buses", "fault_starts", "fault_durations",
           "operating_points")


def with_settings(study: Study, settings: Mapping) -> Study:
    """``study`` with the fields ``settings`` gives (unchecked: see :func:`check_study`); a bound given as
    one number applies to every shed bus, and new shed buses keep the study's bounds if those are uniform."""
    unknown = [k for k in settings if k not in SETTINGS]
    if unknown:
        raise EnvError(f"{study.name} study: unknown argument '{unknown[0]}'{did_you_mean(unknown[0], SETTINGS)}")
    new = dict(settings)
    if "fault_start" in new:
        if "fault_starts" in new:
            raise EnvError(f"{study.name} study: give fault_start or fault_starts, not both")
        new["fault_starts"] = (new.pop("fault_start"),)
    for name in _TUPLES:
        if name in new and isinstance(new[name], (list, tuple, np.ndarray)):
            new[name] = tuple(new[name])
    n = len(new.get("shed_buses", study.shed_buses))
    for bound in ("action_low", "action_high"):
        value = new.get(bound, getattr(study, bound))
        if _is_number(value) or (bound not in new and len(set(value)) == 1):
            new[bound] = (value if _is_number(value) else value[0],) * n
    return dataclasses.replace(study, **new)


def check_study(study: Study, case: Case) -> Study:
    """``study`` itself if every field is valid on ``case``; else an EnvError naming the field."""
    fail = _Failer(study)
    for name in ("t_end", "control_interval", "sample_interval", "dt", "hard_limit_s", "hard_limit_v"):
        fail.unless(_positive(getattr(study, name)), name, "a finite number > 0")
    for name in ("c1", "c2", "c3", "prefault_penalty", "unstable_penalty", "min_shed"):
        fail.unless(_is_number(getattr(study, name)) and math.isfinite(getattr(study, name))
                    and getattr(study, name) >= 0, name, "a finite number >= 0")
    for name in ("observe_load_status", "hard_limit_ends", "hard_limit_envelope"):
        fail.unless(isinstance(getattr(study, name), bool), name, "true or false")
    fail.unless(study.reward_kind in REWARD_KINDS, "reward_kind", f"one of {', '.join(REWARD_KINDS)}")
    _check_grid(study, fail)
    samples = round(study.t_end / study.sample_interval)
    fail.unless(isinstance(study.history, int) and not isinstance(study.history, bool) and study.history >= 1,
                "history", "an integer >= 1")
    if study.history > samples:
        raise EnvError(f"{study.name} study: history = {study.history} samples is longer than an episode "
                       f"({samples} samples of {study.sample_interval} s)")
    for name in ("observed", "shed_buses", "fault_buses", "fault_starts", "fault_durations", "operating_points"):
        fail.unless(isinstance(getattr(study, name), tuple), name, "a list")
        if not getattr(study, name):
            raise EnvError(f"{study.name} study: {name} must not be empty")
    for name in ("observed", "shed_buses", "fault_buses"):
        _check_buses(getattr(study, name), name, case, fail)
    _check_bounds(study, fail)
    for name in ("fault_starts", "fault_durations"):
        fail.unless(all(_is_number(x) for x in getattr(study, name)), name, "a list of numbers")
    return study


class _Failer:
    """Raises one-line EnvErrors naming the study, the argument and its value."""

    def __init__(self, study: Study):
        self.study = study

    def unless(self, ok: bool, name: str, what: str) -> None:
        if not ok:
            raise EnvError(f"{self.study.name} study: {name} = {cut(repr(getattr(self.study, name)))} must be {what}")


def _is_number(x) -> bool:
    return not isinstance(x, bool) and isinstance(x, (int, float, np.integer, np.floating))


def _positive(x) -> bool:
    return _is_number(x) and math.isfinite(x) and x > 0


MAX_EPISODE_STEPS = 200_000
"""Integration steps an episode may take (1000 s at dt = 5 ms): beyond, a typo, not a study."""


def _check_grid(study: Study, fail: _Failer) -> None:
    """The time grid nests: t_end a multiple of control_interval, of sample_interval, of dt."""
    for big, small in (("t_end", "control_interval"), ("control_interval", "sample_interval"),
                       ("sample_interval", "dt")):
        b, s = getattr(study, big), getattr(study, small)
        n = round(b / s)
        if n < 1 or abs(n * s - b) > 1e-9:
            raise EnvError(f"{study.name} study: {big} = {b} must be a whole multiple of {small} = {s}")
    if study.t_end / study.dt > MAX_EPISODE_STEPS:
        raise EnvError(f"{study.name} study: t_end = {study.t_end} s is {study.t_end / study.dt:.3g} integration "
                       f"steps of dt = {study.dt} s; at most {MAX_EPISODE_STEPS:,} an episode")


def _check_buses(buses: tuple, name: str, case: Case, fail: _Failer) -> None:
    for b in buses:
        whole = isinstance(b, (int, np.integer)) or (isinstance(b, float) and b.is_integer())
        if isinstance(b, bool) or not whole:
            raise EnvError(f"{fail.study.name} study: {name}: {b!r} is not a bus number")
        try:
            case.bus_index(int(b))
        except KeyError:
            raise EnvError(f"{fail.study.name} study: {name}: case '{case.name}' has no bus {b}") from None


def _check_bounds(study: Study, fail: _Failer) -> None:
    n = len(study.shed_buses)
    for name in ("action_low", "action_high"):
        bounds = getattr(study, name)
        fail.unless(isinstance(bounds, tuple) and len(bounds) == n and all(
            _is_number(x) and math.isfinite(x) for x in bounds), name, f"{n} finite numbers (one per shed bus)")
    fail.unless(all(lo < hi <= 0 for lo, hi in zip(study.action_low, study.action_high)), "action_low",
                "below action_high at every shed bus, with action_high <= 0")
    largest = min(-lo for lo in study.action_low)
    if study.min_shed >= largest:
        raise EnvError(f"{study.name} study: min_shed = {study.min_shed} must be in [0, {largest:g}) "
                       "(below the largest shed of an action)")

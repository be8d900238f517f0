"""FIDVR emergency load shedding over a study (EXARL-PARS paper §3.2; RLGC's IEEE 300 study).

A three-phase bus fault self-clears; composite loads and A/C motors stall and hold the voltage
down (fault-induced delayed voltage recovery). Every ``control_interval`` the agent sheds a
fraction of the *initial* load at the study's shed buses. What is observed and shed, the faults,
the reward and the time grid come from a :class:`~exarl.shedding.study.Study`
(:mod:`exarl.shedding.studies`: the 39-bus study, RLGC's IEEE 300 ones, or a user's file in
RLGC's format), each of its fields an argument of the env.

:class:`LoadSheddingEnv` is the physics: K episodes simulated together by
:class:`exarl.grid.simulator.Simulator` (an exarl batched pool), observing every sample of the
last control step. :func:`load_shedding` puts the observation bookkeeping around it as pool
wrappers (:mod:`exarl.envs.wrappers`): the last ``history`` samples, deviations from the
operating point, a time limit. :class:`LoadSheddingGymEnv` is the same as a one-episode
Gymnasium env. Registered: ``exarl/IEEE39LoadShedding-v0`` and ``exarl/IEEE300LoadShedding-v0``
(``gym.make`` after ``import exarl``; ``study="ieee300_46"`` for the 46-bus variant).

Observation (sample_size·history,): a sample is |V| (pu) at the observed buses then, with
``observe_load_status``, the remaining load fraction at the shed buses, taken every
``sample_interval``; the last ``history`` samples, oldest first. With ``observe_deviation``
each sample minus the episode's operating point (0 before the fault: a network without biases
then outputs exactly 0 there, whatever its weights).
Action (n_shed,): Box(action_low, action_high): minus the fraction of the initial load to shed
now at each bus (values outside the box are clipped; NaN, inf or a wrong shape is an error).

Reward per control step: :class:`Reward`. Which episode a reset seed plays: with ``scenarios``
(a list, a CSV file or a set the study names, see :mod:`exarl.shedding.scenarios`) seed s plays
``scenarios[s mod n]``, so seeds 0..n-1 run the whole set; otherwise the fault bus, start,
duration and operating point are drawn from the study's candidates by the seed.

Two HADREC details settled from its source (pnnl/HADREC, ``GridPackPowerDynSimEnv``), the
``hadrec`` reward: the shed cost is charged on the whole initial bus load (HADREC overwrites its
json's ``actionBusesPValue`` with ``getBusTotalLoadPower``), and the pre-fault penalty is per bus
shed. Two differences, kept on purpose: HADREC charges the requested fraction even beyond the
load left, exarl the load actually removed; and where HADREC adds -M to the step's reward,
exarl's step reward is -M (Eq. 1 of the paper).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from exarl.envs.wrappers import Deviation, SampleHistory, TimeLimit
from exarl.errors import EnvError, cut
from exarl.grid.recovery import DEADLINES, LEVELS, envelope
from exarl.grid.scenario import Scenario
from exarl.grid.simulator import Simulator
from exarl.shedding.scenarios import check_scenario, named_operating_point, parse_scenario, scenario_set
from exarl.shedding.studies import study_on_case
from exarl.shedding.study import SETTINGS, Study, check_study, with_settings

DRAWN = ("fault_buses", "fault_durations", "operating_points", "fault_start", "fault_starts")
"""Study fields that only choose drawn episodes (no effect with ``scenarios``)."""


@dataclass(frozen=True)
class Reward:
    """The reward per control step (Eq. 1 of the paper; RLGC's, with ``kind="rlgc"``), for B episodes.

    With T_pf the fault clearing time and V_i the observed voltages at the end of the step::

        -M (and the episode ends)     if t > T_pf + hard_limit_s and any V_i < hard_limit_v

    (the -M looks at every observation sample of the step, not only its last: a voltage that dips
    below the limit between control steps fails, and does not escape the -M; with
    ``hard_limit_envelope`` it applies to the envelope's 0.8 and 0.9 pu levels too)
        c1 sum_i dV_i - c2 sum_j dP_j - c3 n_invalid - c_pre n_prefault    otherwise

    With ``hard_limit_ends`` false the -M is charged once, at the first such step, and the
    episode runs on under the per-step terms: a voltage that stays low keeps costing c1 dV every
    step, so how far and how long it stays low counts, not only whether it does (a training
    signal for schedules that shed too little; see the README).

    dV_i = min(V_i - v(t - T_pf), 0) with the recovery envelope v = 0.7 / 0.8 / 0.9 / 0.95 for
    t - T_pf in [0, 0.33) / [0.33, 0.5) / [0.5, 1.5) / >= 1.5 (0.95 before the fault, no
    voltage term while faulted); dP_j the load removed now at bus j (pu on 100 MVA); n_invalid
    the buses an action sheds whose load is already gone; n_prefault the buses it sheds before
    the fault (``kind="hadrec"``) or 1 if it sheds any (``kind="rlgc"``, where such a shed is not
    carried out; a no-fault episode's "fault" is at its start time too).
    """

    c1: float = 260.0
    c2: float = 150.0
    c3: float = 3.0
    prefault_penalty: float = 100.0
    unstable_penalty: float = 1000.0
    hard_limit_s: float = 4.0
    hard_limit_v: float = 0.95
    """Voltage (pu) every observed bus must hold from ``hard_limit_s`` after clearing."""
    hard_limit_ends: bool = True
    """Whether the -M ends the episode (Eq. 1) or is charged once, the episode running on."""
    hard_limit_envelope: bool = False
    """Whether the -M also applies below the envelope's earlier levels after their deadlines (0.8 pu
    from 0.33 s, 0.9 pu from 0.5 s after clearing), not only below ``hard_limit_v`` after ``hard_limit_s``."""
    kind: str = "hadrec"
    """How a shed before the fault counts (:data:`exarl.shedding.study.REWARD_KINDS`)."""

    @classmethod
    def of(cls, study: Study) -> Reward:
        """The reward of ``study``."""
        return cls(study.c1, study.c2, study.c3, study.prefault_penalty, study.unstable_penalty, study.hard_limit_s,
                   study.hard_limit_v, study.hard_limit_ends, study.hard_limit_envelope, study.reward_kind)

    @property
    def sheds_before_the_fault(self) -> bool:
        """Whether a shed before the fault is carried out (HADREC) or ignored (RLGC)."""
        return self.kind == "hadrec"

    def required(self, since: np.ndarray) -> np.ndarray:
        """Voltage (pu) below which the -M applies, ``since`` s after clearing (0: none)."""
        floor = np.where(since > self.hard_limit_s, self.hard_limit_v, 0.0)
        if not self.hard_limit_envelope:
            return floor
        earlier = np.select([since >= d - 1e-9 for d in DEADLINES[1::-1]], LEVELS[1::-1], 0.0)  # "within d s"
        return np.maximum(floor, earlier)

    def __call__(self, t, fault_start: np.ndarray, clear_time: np.ndarray, v: np.ndarray,
                 shed_pu: np.ndarray, invalid: np.ndarray, prefault: np.ndarray,
                 charged: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(reward (B,), unstable (B,) bool) of a step ending at ``t`` with observed voltages ``v``
        (B, n_observed) -- or at the step's sample times ``t`` (S,), the last its end, with ``v``
        (S, B, n_observed): the -M then looks at every sample, the other terms at the last --, load
        removed ``shed_pu`` (B, n_shed) pu, and (B, n_shed) masks of invalid and pre-fault sheds of
        the action that started the step; ``charged`` (B,) marks the episodes already charged -M
        (they get the per-step terms instead)."""
        times, samples = np.atleast_1d(t), v.reshape(-1, *v.shape[-2:])
        t, v = times[-1], samples[-1]
        faulted = (t > fault_start) & (t <= clear_time)
        since = np.where(t > fault_start, t - clear_time, -1.0)
        dv = np.minimum(v - envelope(since)[:, None], 0.0).sum(axis=1)
        n_prefault = prefault.sum(axis=1) if self.sheds_before_the_fault else prefault.any(axis=1)
        reward = (self.c1 * np.where(faulted, 0.0, dv) - self.c2 * shed_pu.sum(axis=1)
                  - self.c3 * invalid.sum(axis=1) - self.prefault_penalty * n_prefault)
        unstable = (samples < self.required(times[:, None] - clear_time)[:, :, None]).any(axis=(0, 2))
        penalized = unstable if charged is None else unstable & ~charged
        return np.where(penalized, -self.unstable_penalty, reward), unstable


class LoadSheddingEnv:
    """K load-shedding episodes of a study stepped together (an exarl pool, see :mod:`exarl.envs.pool`),
    each observation every sample of the last control step (K, samples_per_step·sample_size).

    Parameters
    ----------
    num_envs : int
        K, episodes simulated together.
    study : str, path or mapping
        A built-in study (``ieee39``, ``ieee300``, ``ieee300_46``), or a study file in RLGC's
        format (:mod:`exarl.shedding.rlgc_study`) or its keys as a mapping.
    case, dyr : str, optional
        The case: a built-in case, an exarl JSON case, or a PSS/E raw file with its ``dyr``; for
        the IEEE 300 studies RLGC's ``testData/IEEE300`` folder. Default: the study's (ieee39:
        ``ieee39_gridpack``).
    scenarios : str, path or list, optional
        A fixed scenario list (see the module docstring); ``None`` draws from the study's candidates.
    record : bool
        Record every integration step's observed voltages (``self.sim.trace()``; evaluation).
    **settings
        Any field of :class:`~exarl.shedding.study.Study` (``t_end``, ``c1``, ``hard_limit_s``,
        ``observed``, ``shed_buses``, ``action_low``, ``fault_buses``, ...; ``fault_start`` for one
        start): the study with those changed. ``hard_limit_s``, given, must fall inside the
        episodes (the -M could never apply otherwise).
    """

    batched = True

    def __init__(self, num_envs: int = 1, study="ieee39", case=None, dyr=None, scenarios=None, record: bool = False,
                 **settings):
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise EnvError(f"load shedding: num_envs = {num_envs!r} must be an integer >= 1")
        described, self.case, flow = study_on_case(study, case, dyr)
        self.study = check_study(with_settings(described, settings), self.case)
        self.label = f"{self.study.name} study"
        self.num_envs = num_envs
        s = self.study
        self.control_interval, self.sample_interval, self.dt, self.t_end = (
            s.control_interval, s.sample_interval, s.dt, s.t_end)
        self._set_scenarios(scenarios, [k for k in DRAWN if k in settings])
        if "hard_limit_s" in settings:
            self._check_hard_limit()
        self.sim = Simulator(self.case, batch=num_envs, dt=s.dt, observe=s.observed, controlled=s.shed_buses, pf=flow,
                             record=record)
        self.reward = Reward.of(s)
        self.steps_per_episode = int(round(s.t_end / s.control_interval))
        self.samples_per_step = int(round(s.control_interval / s.sample_interval))
        self._set_initial_load()
        self.observation_space = gym.spaces.Box(0.0, 5.0, (s.sample_size * self.samples_per_step,), dtype=np.float64)
        self.action_space = gym.spaces.Box(np.array(s.action_low), np.array(s.action_high), dtype=np.float64)
        self._shed_max = -self.action_space.low
        self._shed_min = np.maximum(-self.action_space.high, 0.0)
        self.scenarios: list[Scenario] = []

    def _set_scenarios(self, scenarios, drawn: list[str]) -> None:
        """The fixed scenario list, or the candidates episodes are drawn from (``drawn``: those given)."""
        if scenarios is not None:
            if drawn:
                raise EnvError(f"{self.label}: {', '.join(drawn)} {'has' if len(drawn) == 1 else 'have'} no "
                               "effect with scenarios (each scenario sets its own fault, start and operating point): "
                               "give one or the other")
            self.scenario_list = scenario_set(scenarios, check=self.check_scenario, sets=self.study.sets)
            return
        self.scenario_list = None
        s = self.study
        self.operating_points = tuple(named_operating_point(name) for name in s.operating_points)
        for start in s.fault_starts:
            for d in s.fault_durations:
                self.check_scenario(Scenario(s.fault_buses[0], start, d), "fault_durations")

    def _check_hard_limit(self) -> None:
        s = self.study
        first_clearing = min(x.fault_end if x.has_fault else x.fault_start
                             for x in self.scenario_list or [Scenario(None, min(s.fault_starts))])
        if first_clearing + s.hard_limit_s >= s.t_end:
            raise EnvError(f"{self.label}: hard_limit_s = {s.hard_limit_s} s after clearing (at "
                           f"{first_clearing:g} s or later) is past the episode's end (t_end = {s.t_end} s): the -M "
                           "could never apply; lengthen t_end or shorten hard_limit_s")

    def check_scenario(self, s: Scenario, where: str) -> Scenario:
        """``s`` itself if this env can play it: finite times on the integration grid, the fault over
        before the episode ends, the fault bus in the case; an EnvError naming ``where`` otherwise."""
        check_scenario(s, f"{self.label}: {where}")
        for name, value in (("fault_start", s.fault_start), ("fault end", s.fault_end)):
            if abs(value / self.dt - round(value / self.dt)) > 1e-6:
                raise EnvError(f"{self.label}: {where}: {name} = {value:g} s is not a multiple of dt = {self.dt} s")
        if s.has_fault:
            if s.fault_end >= self.t_end:
                raise EnvError(f"{self.label}: {where}: the fault at bus {s.fault_bus} ends at {s.fault_end:g} s, "
                               f"not before the episode does (t_end = {self.t_end} s)")
            try:
                self.case.bus_index(s.fault_bus)
            except KeyError:
                raise EnvError(f"{self.label}: {where}: case '{self.case.name}' has no bus {s.fault_bus}") from None
        return s

    def scenario(self, seed: int) -> Scenario:
        """The fault of the episode started from ``seed``."""
        if self.scenario_list is not None:
            return self.scenario_list[int(seed) % len(self.scenario_list)]
        s, rng = self.study, np.random.default_rng(seed)
        bus = s.fault_buses[int(rng.integers(len(s.fault_buses)))]
        duration = s.fault_durations[int(rng.integers(len(s.fault_durations)))]
        # one point, one start: no draw (the episodes of before these were candidates)
        point = self.operating_points[int(rng.integers(len(self.operating_points)))] if len(
            self.operating_points) > 1 else self.operating_points[0]
        start = s.fault_starts[int(rng.integers(len(s.fault_starts)))] if len(s.fault_starts) > 1 else s.fault_starts[0]
        return Scenario(bus, start, duration, seed=seed, **point)

    def reset(self, seeds: Sequence[int] | None = None, *, scenarios: Sequence[Scenario] | None = None) -> np.ndarray:
        """Start one episode per seed (the copies past len(seeds) repeat the last one: one array step
        runs all), or per scenario of ``scenarios`` (K of them)."""
        if (seeds is None) == (scenarios is None):
            raise EnvError(f"{self.label}: reset takes seeds or scenarios, one of the two")
        if scenarios is None:
            seeds = list(seeds) + [seeds[-1]] * (self.num_envs - len(seeds))
            scenarios = [self.scenario(int(s)) for s in seeds]
        scenarios = list(scenarios)
        for i, s in enumerate(scenarios):
            self.check_scenario(s, f"scenario {i}")
        self.scenarios = scenarios
        obs = self.sim.reset(scenarios)
        self._set_initial_load()
        self.fault_time = np.array([s.fault_start for s in scenarios])
        self.clear_time = np.array([s.fault_end if s.has_fault else s.fault_start for s in scenarios])
        self.steps = 0
        self.charged = np.zeros(len(scenarios), bool)
        """Episodes charged the -M already (with ``hard_limit_ends`` false)."""
        return np.tile(self._sample(obs), self.samples_per_step)

    def step(self, actions: np.ndarray, active: np.ndarray):
        """Apply ``actions`` (K, n_shed) to the active episodes, simulate one control interval.

        Returns observations (K, samples_per_step·sample_size), rewards (K,) (NaN for a diverged
        simulation), terminated (K,) (the -M with ``hard_limit_ends``, or diverged) and truncated
        (K,) (at ``t_end``).
        """
        actions = _numbers(actions, f"{self.label}: actions")
        if actions.shape != (self.num_envs, len(self.study.shed_buses)):
            raise EnvError(f"{self.label}: actions must have shape {(self.num_envs, len(self.study.shed_buses))}, "
                           f"got {actions.shape}")
        if not np.isfinite(actions).all():
            rows = np.flatnonzero(~np.isfinite(actions).all(axis=1)).tolist()
            raise EnvError(f"{self.label}: non-finite action in episode(s) {rows[:5]}: {actions[rows[0]]}")
        sim, min_shed = self.sim, self.study.min_shed
        t0 = sim.t
        want = np.clip(-actions, self._shed_min, self._shed_max)
        want = np.where(want > min_shed, want, 0.0) * np.asarray(active, bool)[:, None]
        remaining = sim.observation()["load_fraction"]
        invalid = (want > 0) & (remaining <= min_shed)
        prefault = (want > 0) & (t0 < self.fault_time)[:, None]
        if not self.reward.sheds_before_the_fault:
            want = np.where(prefault, 0.0, want)
        shed = sim.shed(want)
        times, voltages, samples = [], [], []
        for _ in range(self.samples_per_step):
            obs = sim.advance(self.sample_interval)
            times.append(sim.t)
            voltages.append(obs["v"])
            samples.append(self._sample(obs))
        reward, unstable = self.reward(np.array(times), self.fault_time, self.clear_time, np.array(voltages),
                                       shed * self.initial_load_pu, invalid, prefault, self.charged)
        self.charged |= unstable
        reward = np.where(obs["diverged"], np.nan, reward)
        self.steps += 1
        terminated = (unstable & self.reward.hard_limit_ends) | obs["diverged"]
        truncated = np.full(self.num_envs, self.steps >= self.steps_per_episode)
        return np.concatenate(samples, axis=1), reward, terminated, truncated

    def _set_initial_load(self) -> None:
        self.initial_load_pu = self.sim.initial_load_pu * self.case.base_mva / 100.0
        """Initial load at the shed buses of each episode (K, n_shed), pu on 100 MVA (it depends on
        the episode's operating point): what shed fractions and the shed cost refer to."""

    def _sample(self, obs: dict) -> np.ndarray:
        if self.study.observe_load_status:
            return np.concatenate([obs["v"], obs["load_fraction"]], axis=1)
        return obs["v"]

    def close(self) -> None:
        pass


def load_shedding(num_envs: int = 1, *, observe_deviation: bool = False, max_episode_steps: int | None = None,
                  **kwargs):
    """The load-shedding pool of ``exarl/IEEE39LoadShedding-v0``: :class:`LoadSheddingEnv` (``kwargs``;
    the ``ieee39`` study by default) observing its study's last ``history`` samples
    (:class:`~exarl.envs.wrappers.SampleHistory`), as deviations from the operating point with
    ``observe_deviation`` (:class:`~exarl.envs.wrappers.Deviation`), truncated after
    ``max_episode_steps`` control steps if given (:class:`~exarl.envs.wrappers.TimeLimit`)."""
    if not isinstance(observe_deviation, bool):
        raise EnvError(f"load shedding: observe_deviation = {observe_deviation!r} must be true or false")
    env = LoadSheddingEnv(num_envs, **kwargs)
    pool = Deviation(env, env.study.sample_size) if observe_deviation else env
    pool = SampleHistory(pool, env.study.history, env.study.sample_size)
    if max_episode_steps:
        if max_episode_steps > env.steps_per_episode:
            raise EnvError(f"{env.label}: max_episode_steps = {max_episode_steps} is longer than an episode "
                           f"({env.steps_per_episode} steps of {env.control_interval} s in t_end = {env.t_end} s): "
                           "no effect")
        pool = TimeLimit(pool, max_episode_steps)
    return pool


load_shedding.batched = True  # exarl's pool interface: make_pool builds the K copies in one


def ieee300(num_envs: int = 1, **kwargs):
    """The pool of ``exarl/IEEE300LoadShedding-v0``: :func:`load_shedding` of the ``ieee300`` study by default."""
    return load_shedding(num_envs, **{"study": "ieee300", **kwargs})


ieee300.batched = True

ARGUMENTS = ("study", "case", "dyr", "scenarios", "observe_deviation", "max_episode_steps", *SETTINGS)
"""The keyword arguments of :func:`load_shedding` (``num_envs`` and ``record`` aside)."""


class LoadSheddingGymEnv(gym.Env):
    """The same environment as a plain Gymnasium env (one episode at a time; arguments of :func:`load_shedding`).

    ``reset(seed=s)`` plays the scenario of seed s (see :meth:`LoadSheddingEnv.scenario`);
    ``reset(options={"fault_bus": 15, "fault_duration": 0.1})`` plays that fault (also
    ``"fault_start"``, default the study's first, and ``"operating_point"``; a ``fault_bus`` of
    None, or ``{"scenario": Scenario(...)}``, as given). ``info`` carries the scenario, and after a
    step the MW shed at each shed bus.
    """

    metadata = {"render_modes": []}

    def __init__(self, **kwargs):
        if "num_envs" in kwargs:
            raise EnvError("load shedding: the Gymnasium env is one episode at a time: use exarl's batched pool "
                           "for num_envs")
        self.pool = load_shedding(1, **kwargs)
        self.core = self.pool.unwrapped
        """The :class:`LoadSheddingEnv` under the wrappers (its simulator, study, scenarios)."""
        self.observation_space = self.pool.observation_space
        self.action_space = self.pool.action_space
        self._active = np.ones(1, bool)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if options:
            obs = self.pool.reset(scenarios=[_scenario_option(options, self.core.study.fault_starts[0])])
        else:
            episode_seed = int(self.np_random.integers(2**31 - 1)) if seed is None else int(seed)
            obs = self.pool.reset([episode_seed])
        return obs[0].copy(), {"scenario": self.core.scenarios[0]}

    def step(self, action):
        action = _numbers(action, f"{self.core.label}: the action")
        if action.shape != self.action_space.shape:
            raise EnvError(f"{self.core.label}: action must have shape {self.action_space.shape}, got {action.shape}")
        before = self.core.sim.online[:, 0].copy()
        obs, reward, terminated, truncated = self.pool.step(action[None], self._active)
        shed_mw = (before - self.core.sim.online[:, 0]) * self.core.initial_load_pu[0] * 100.0
        info = {"scenario": self.core.scenarios[0], "shed_mw": dict(zip(self.core.study.shed_buses, shed_mw.tolist()))}
        return obs[0].copy(), float(reward[0]), bool(terminated[0]), bool(truncated[0]), info


def ieee300_gym(**kwargs) -> LoadSheddingGymEnv:
    """``gym.make("exarl/IEEE300LoadShedding-v0")``: :class:`LoadSheddingGymEnv` of the ``ieee300`` study by default."""
    return LoadSheddingGymEnv(**{"study": "ieee300", **kwargs})


def _scenario_option(options: dict, fault_start: float) -> Scenario:
    if "scenario" in options:
        if set(options) != {"scenario"} or not isinstance(options["scenario"], Scenario):
            raise EnvError("reset options: 'scenario' must be a Scenario and come alone")
        return options["scenario"]
    return parse_scenario({"fault_start": fault_start, **options}, "reset options")


def _numbers(values, where: str) -> np.ndarray:
    """``values`` as a float array; an EnvError naming ``where`` if they are not numbers."""
    try:
        return np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise EnvError(f"{where} must be numbers, got {cut(repr(values))}") from None

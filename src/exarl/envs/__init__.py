"""Environment registry: Gymnasium ids, ``module:Class`` entry points and exarl's own envs.

Every environment is used through a *pool* of K copies stepped together (see
:mod:`exarl.envs.pool`): a Gymnasium env becomes a :class:`ListPool` of K instances; an exarl
batched env (``batched = True`` on the class) simulates the K episodes in one array step.
"""

from __future__ import annotations

import importlib
import inspect
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym

from exarl.envs.pool import ListPool, Pool
from exarl.errors import EnvError, cut, did_you_mean, one_line


# Every field's docstring documents its key (its first paragraph is the key's row in README.md's
# configuration table, :func:`exarl.config.config_table`).
@dataclass
class EnvConfig:
    """The environment's settings: the ``[env]`` section."""

    id: str = "CartPole-v1"
    """Gymnasium id, an exarl env id (`exarl envs`) or a `module:Class` entry point"""
    kwargs: dict = field(default_factory=dict)
    """keyword arguments passed to the environment's constructor"""
    max_episode_steps: int = 0
    """episode step limit; 0 keeps the environment's own limit"""

    def problems(self) -> list[tuple[bool, str]]:
        """``(is wrong, message)`` of every check of these settings (the id is checked when the env is built)."""
        return [(self.max_episode_steps < 0, "env.max_episode_steps must be >= 0")]


@dataclass(frozen=True)
class ExarlEnv:
    """One of exarl's own environments: the entry point exarl trains on (``module:Class``, a
    batched pool or a Gymnasium env), the Gymnasium env ``gym.make`` builds, a one-line summary."""

    entry_point: str
    gym_entry_point: str
    summary: str


EXARL_ENVS: dict[str, ExarlEnv] = {
    "exarl/Latency-v0": ExarlEnv(
        "exarl.envs.latency:LatencyEnv", "exarl.envs.latency:LatencyEnv",
        "synthetic env with a set cost per step and fixed or random episode lengths (scaling tests)",
    ),
    "exarl/IEEE39LoadShedding-v0": ExarlEnv(
        "exarl.shedding.env:load_shedding", "exarl.shedding.env:LoadSheddingGymEnv",
        "IEEE 39-bus FIDVR emergency load shedding at 504/507/518 (batched transient simulation)",
    ),
    "exarl/IEEE300LoadShedding-v0": ExarlEnv(
        "exarl.shedding.env:ieee300", "exarl.shedding.env:ieee300_gym",
        "IEEE 300-bus zone-1 FIDVR load shedding at 20 composite loads, RLGC's study (case = RLGC's testData/IEEE300)",
    ),
}


def register_with_gymnasium() -> None:
    """Make exarl's envs ``gym.make``-able (done on ``import exarl``; registering imports nothing)."""
    for env_id, entry in EXARL_ENVS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry.gym_entry_point)


register_with_gymnasium()


def _import_module(module_name: str, context: str) -> Any:
    if not module_name.strip():
        raise EnvError(f"environment id '{cut(context)}': no module name before ':' "
                       "(expected a Gymnasium id, module:Class or module:EnvId)")
    try:
        return importlib.import_module(module_name)
    except ImportError as err:
        raise EnvError(f"{cut(context)}: cannot import module '{cut(module_name)}': {err}") from None
    except (ValueError, TypeError) as err:  # "..", "a..b": not a module name at all
        raise EnvError(f"{cut(context)}: '{cut(module_name)}' is not a module name ({err})") from None


def _import(entry_point: str, context: str) -> Any:
    module_name, _, attr = entry_point.partition(":")
    module = _import_module(module_name, context)
    try:
        ctor = getattr(module, attr)
    except AttributeError:
        raise EnvError(f"{cut(context)}: module '{cut(module_name)}' has no attribute '{cut(attr)}'") from None
    if not callable(ctor):
        raise EnvError(f"{cut(context)}: {type(ctor).__name__} '{cut(attr)}' is not an environment class or factory")
    return ctor


def resolve(env_id: str) -> Callable[..., Any]:
    """The constructor of ``env_id``: a class or factory accepting the env's keyword arguments."""
    if env_id in EXARL_ENVS:
        return _import(EXARL_ENVS[env_id].entry_point, env_id)
    module_name, colon, attr = env_id.partition(":")
    if colon and attr.isidentifier():
        return _import(env_id, env_id)
    if colon:  # Gymnasium's "module:EnvId" form: importing the module registers the id
        _import_module(module_name, env_id)
        env_id = attr
    if env_id in gym.registry:
        return lambda **kwargs: gym.make(env_id, **kwargs)
    names = list(gym.registry) + list(EXARL_ENVS)
    hint = did_you_mean(env_id, names, 0.6, otherwise=" (see 'exarl envs')")
    raise EnvError(f"unknown environment id '{cut(env_id)}'{hint}")


def make_pool(config: EnvConfig, k: int, comm: Any = None) -> Pool:
    """K copies of the configured env, stepped together. ``comm`` goes to envs that take it."""
    if not isinstance(config.id, str) or not isinstance(config.kwargs, dict):
        raise EnvError(f"env.id = {cut(repr(config.id))} must be a string and env.kwargs = {cut(repr(config.kwargs))} "
                       "a table of keyword arguments")
    ctor = resolve(config.id)
    kwargs = dict(config.kwargs)
    if comm is not None and _accepts(ctor, "comm"):
        kwargs["comm"] = comm
    if getattr(ctor, "batched", False):
        if config.max_episode_steps:
            kwargs["max_episode_steps"] = config.max_episode_steps
        pool = _construct(ctor, config.id, num_envs=k, **kwargs)
        _check_env(pool, config.id, batched=True)
    else:
        pool = ListPool([_make_one(ctor, config, kwargs, check=(i == 0)) for i in range(k)])
    check_spaces(pool, config.id)
    return pool


def reward_threshold(env_id: str) -> float | None:
    """The return at which Gymnasium counts ``env_id`` as solved, if its registration gives one."""
    return gym.spec(env_id).reward_threshold if env_id in gym.registry else None


def probe_spaces(config: EnvConfig) -> tuple[gym.Space, gym.Space]:
    """Observation and action space of the configured env (builds one copy, checks them)."""
    pool = make_pool(config, 1)
    try:
        return pool.observation_space, pool.action_space
    finally:
        pool.close()


def _make_one(ctor: Any, config: EnvConfig, kwargs: dict, check: bool) -> gym.Env:
    """One env copy. Only the first keeps Gymnasium's passive env checker: it catches API
    errors of a user's env on the first reset and step; on every copy it would only cost time."""
    if config.id in gym.registry and config.id not in EXARL_ENVS:
        kwargs = {**kwargs, "disable_env_checker": not check}
        if config.max_episode_steps:
            kwargs["max_episode_steps"] = config.max_episode_steps
        return _construct(ctor, config.id, **kwargs)
    env = _check_env(_construct(ctor, config.id, **kwargs), config.id)
    return gym.wrappers.TimeLimit(env, config.max_episode_steps) if config.max_episode_steps else env


def _accepts(ctor: Any, name: str) -> bool:
    """Whether ``ctor`` names ``name`` among its parameters."""
    try:
        return name in inspect.signature(ctor).parameters
    except (TypeError, ValueError):
        return False


INTERNAL_KWARGS = ("disable_env_checker", "num_envs", "comm")
"""Arguments exarl itself passes to a constructor: never named as the user's."""


def _construct(ctor: Any, env_id: str, **kwargs: Any) -> Any:
    """``ctor(**kwargs)``; an env refusing its arguments (TypeError / ValueError, or an assertion
    on arguments given) is a one-line EnvError. Warnings of a constructor that fails are dropped
    (the error says what matters); those of one that succeeds are shown as usual."""
    given = sorted(k for k in kwargs if k not in INTERNAL_KWARGS)
    refusals = (TypeError, ValueError, OverflowError) + ((AssertionError,) if given else ())
    with warnings.catch_warnings(record=True) as caught:
        try:
            env = ctor(**kwargs)
        except refusals as err:
            args = f" {cut(', '.join(given), 60)}" if given else " (none given)"
            raise EnvError(f"{cut(env_id)}: bad env arguments{args}: {one_line(err, 200)}") from None
        except (gym.error.Error, ImportError) as err:  # e.g. DependencyNotInstalled: cannot run here
            raise EnvError(f"{cut(env_id)}: {one_line(err, 200)}") from None
    for w in caught:
        key = (w.category, str(w.message), w.filename, w.lineno)
        if key not in _SHOWN:  # once, as Python's default filter would (K copies warn alike)
            _SHOWN.add(key)
            warnings.showwarning(w.message, w.category, w.filename, w.lineno, w.file, w.line)
    return env


_SHOWN: set[tuple] = set()


def _check_env(env: Any, env_id: str, batched: bool = False) -> Any:
    """``env`` itself if it looks like an environment (a ``module:Class`` may name anything)."""
    needs = ("reset", "step", "observation_space", "action_space") + (("num_envs",) if batched else ())
    missing = [name for name in needs if not hasattr(env, name)]
    if missing:
        raise EnvError(f"{cut(env_id)}: the entry point returned {type(env).__name__}, not an environment "
                       f"(no {', '.join(missing)})")
    return env


def check_spaces(pool: Pool, env_id: str) -> None:
    """exarl policies need a flat Box observation and a Discrete or flat Box action."""
    obs, act = pool.observation_space, pool.action_space
    env_id = cut(env_id)
    if not (isinstance(obs, gym.spaces.Box) and len(obs.shape) == 1):
        raise EnvError(f"{env_id}: observation space {obs} is not a flat Box (wrap it, e.g. FlattenObservation)")
    if not (isinstance(act, gym.spaces.Discrete) or (isinstance(act, gym.spaces.Box) and len(act.shape) == 1)):
        raise EnvError(f"{env_id}: action space {act} is neither Discrete nor a flat Box")


REQUIRES = {
    "gymnasium.envs.mujoco": "mujoco",
    "gymnasium.envs.box2d": "Box2D",
    "gymnasium.envs.phys2d": "jax",
    "gymnasium.envs.tabular": "jax",
}
"""Packages the Gymnasium env families need that ``gymnasium`` itself does not install."""


def missing_requirement(entry_point: Any) -> str | None:
    """Why an entry point cannot run here (a package not installed), or None; cheap: it looks
    packages up without importing the env modules."""
    import importlib.util

    if not isinstance(entry_point, str):  # Gymnasium's stand-ins for retired envs raise when called
        name = getattr(entry_point, "__name__", "")
        if name.startswith("_raise_"):
            return name.removeprefix("_raise_").removesuffix("_error") + " (a retired env)"
        return None
    module = entry_point.partition(":")[0]
    needed = [pkg for prefix, pkg in REQUIRES.items() if module == prefix or module.startswith(prefix + ".")]
    needed.append(module.split(".")[0])
    for package in needed:
        try:
            if importlib.util.find_spec(package) is None:
                return package
        except (ImportError, ValueError):
            return package
    return None


CANNOT_RUN = " — cannot run here: needs "


def known_envs() -> list[tuple[str, str]]:
    """(id, summary) of exarl's envs and of every registered Gymnasium env; the summary of one
    that cannot run here says what it needs."""
    rows = []
    for name, entry in EXARL_ENVS.items():
        missing = missing_requirement(entry.entry_point)
        rows.append((name, entry.summary + (f"{CANNOT_RUN}{missing}" if missing else "")))
    for name, spec in sorted(gym.registry.items()):
        if name not in EXARL_ENVS:
            entry = spec.entry_point if isinstance(spec.entry_point, str) else getattr(spec.entry_point, "__name__", "")
            missing = missing_requirement(spec.entry_point)
            rows.append((name, f"Gymnasium ({entry})" + (f"{CANNOT_RUN}{missing}" if missing else "")))
    return rows

"""Environment registry: Gymnasium ids, ``module:Class`` entry points and exarl's own envs.

Every environment is used through a *pool* of K copies stepped together (see
:mod:`exarl.envs.pool`): a Gymnasium env becomes a :class:`ListPool` of K instances; an exarl
batched env (``batched = True`` on the class) simulates the K episodes in one array step.
"""

from __future__ import annotations

import difflib
import importlib
import inspect
from dataclasses import dataclass
from typing import Any, Callable

import gymnasium as gym

from exarl.config import EnvConfig
from exarl.envs.pool import ListPool, Pool
from exarl.errors import EnvError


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
        "exarl.shedding.env:LoadSheddingEnv", "exarl.shedding.env:LoadSheddingGymEnv",
        "IEEE 39-bus FIDVR emergency load shedding at 504/507/518 (batched transient simulation)",
    ),
}


def register_with_gymnasium() -> None:
    """Make exarl's envs ``gym.make``-able (done on ``import exarl``; registering imports nothing)."""
    for env_id, entry in EXARL_ENVS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry.gym_entry_point)


register_with_gymnasium()


def _import_module(module_name: str, context: str) -> Any:
    try:
        return importlib.import_module(module_name)
    except ImportError as err:
        raise EnvError(f"{context}: cannot import module '{module_name}': {err}") from None


def _import(entry_point: str, context: str) -> Any:
    module_name, _, attr = entry_point.partition(":")
    module = _import_module(module_name, context)
    try:
        return getattr(module, attr)
    except AttributeError:
        raise EnvError(f"{context}: module '{module_name}' has no attribute '{attr}'") from None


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
    close = difflib.get_close_matches(env_id, names, n=1, cutoff=0.6)
    hint = f" (did you mean '{close[0]}'?)" if close else " (see 'exarl envs')"
    raise EnvError(f"unknown environment id '{env_id}'{hint}")


def make_pool(config: EnvConfig, k: int, comm: Any = None) -> Pool:
    """K copies of the configured env, stepped together. ``comm`` goes to envs that take it."""
    ctor = resolve(config.id)
    kwargs = dict(config.kwargs)
    if comm is not None and _accepts(ctor, "comm"):
        kwargs["comm"] = comm
    if getattr(ctor, "batched", False):
        if config.max_episode_steps:
            kwargs["max_episode_steps"] = config.max_episode_steps
        pool = _construct(ctor, config.id, num_envs=k, **kwargs)
    else:
        pool = ListPool([_make_one(ctor, config, kwargs, check=(i == 0)) for i in range(k)])
    check_spaces(pool, config.id)
    return pool


def _make_one(ctor: Any, config: EnvConfig, kwargs: dict, check: bool) -> gym.Env:
    """One env copy. Only the first keeps Gymnasium's passive env checker: it catches API
    errors of a user's env on the first reset and step; on every copy it would only cost time."""
    if config.id in gym.registry and config.id not in EXARL_ENVS:
        kwargs = {**kwargs, "disable_env_checker": not check}
        if config.max_episode_steps:
            kwargs["max_episode_steps"] = config.max_episode_steps
        return _construct(ctor, config.id, **kwargs)
    env = _construct(ctor, config.id, **kwargs)
    return gym.wrappers.TimeLimit(env, config.max_episode_steps) if config.max_episode_steps else env


def _accepts(ctor: Any, name: str) -> bool:
    """Whether ``ctor`` names ``name`` among its parameters."""
    try:
        return name in inspect.signature(ctor).parameters
    except (TypeError, ValueError):
        return False


def _construct(ctor: Any, env_id: str, **kwargs: Any) -> Any:
    try:
        return ctor(**kwargs)
    except TypeError as err:
        raise EnvError(f"{env_id}: bad env arguments {sorted(kwargs)}: {err}") from None
    except gym.error.Error as err:
        raise EnvError(f"{env_id}: {err}") from None


def check_spaces(pool: Pool, env_id: str) -> None:
    """exarl policies need a flat Box observation and a Discrete or flat Box action."""
    obs, act = pool.observation_space, pool.action_space
    if not (isinstance(obs, gym.spaces.Box) and len(obs.shape) == 1):
        raise EnvError(f"{env_id}: observation space {obs} is not a flat Box (wrap it, e.g. FlattenObservation)")
    if not (isinstance(act, gym.spaces.Discrete) or (isinstance(act, gym.spaces.Box) and len(act.shape) == 1)):
        raise EnvError(f"{env_id}: action space {act} is neither Discrete nor a flat Box")


def known_envs() -> list[tuple[str, str]]:
    """(id, summary) of exarl's envs and of every registered Gymnasium env."""
    rows = [(name, entry.summary) for name, entry in EXARL_ENVS.items()]
    for name, spec in sorted(gym.registry.items()):
        if name not in EXARL_ENVS:
            entry = spec.entry_point if isinstance(spec.entry_point, str) else getattr(spec.entry_point, "__name__", "")
            rows.append((name, f"Gymnasium ({entry})"))
    return rows

"""Run configuration: the components' settings composed, loaded from TOML and ``--set`` overrides.

A config file has the sections ``[env]``, ``[policy]``, ``[agent]`` and ``[train]``; each is a
dataclass of the component it configures (:class:`~exarl.envs.EnvConfig`,
:class:`~exarl.policies.PolicyConfig`, :class:`~exarl.agents.AgentConfig`,
:class:`~exarl.trainer.TrainConfig`), which checks its own keys; every key is a field, with its
docstring as documentation. This module reads TOML, resolves keys and types, and reports unknown
keys, wrong types and values out of range as one :class:`~exarl.errors.ConfigError` naming the
key (and the nearest valid key for a typo).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from exarl.agents import AgentConfig, settings_problems
from exarl.envs import EnvConfig
from exarl.errors import ConfigError, cut, did_you_mean, shown
from exarl.policies import PolicyConfig
from exarl.trainer import TrainConfig

INT64 = 2**63
"""Every integer key lies in [-2**63, 2**63) (what TOML and numpy hold), seeds in [0, 2**63)."""
MAX_SIZE = 1_000_000
"""Upper bound of the counts that size arrays or env pools (directions, episodes, batch)."""
MAX_POOL = 100_000
"""Upper bound of the env copies one process steps together: (train.batch or 2N) x episodes."""


@dataclass
class Config:
    """A run's settings: one section per component, each defined (and checked) by its owner."""

    env: EnvConfig = field(default_factory=EnvConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    agent: AgentConfig = field(default_factory=AgentConfig)
    train: TrainConfig = field(default_factory=TrainConfig)

    def validate(self) -> Config:
        """Check ranges and choices; raise ConfigError naming every bad key at once."""
        a, t = self.agent, self.train
        problems = self._number_problems()
        if problems:  # NaN, inf or out-of-range integers: the range checks below would mislead
            raise ConfigError("; ".join(problems))
        pool = (t.batch or 2 * a.n_directions) * a.episodes_per_candidate
        problems = [
            *settings_problems(a, MAX_SIZE),
            (pool > MAX_POOL and a.n_directions <= MAX_SIZE and a.episodes_per_candidate <= MAX_SIZE
             and t.batch <= MAX_SIZE,
             f"(train.batch or 2 x agent.n_directions) x agent.episodes_per_candidate = {pool:,} env copies in "
             f"one process: at most {MAX_POOL:,} (set train.batch to step fewer candidates together)"),
            *self.policy.problems(),
            *t.problems(MAX_SIZE),
            *self.env.problems(),
        ]
        bad = [msg for failed, msg in problems if failed]
        if bad:
            raise ConfigError("; ".join(bad))
        return self

    def _number_problems(self) -> list[str]:
        """Every float key finite, every integer key an int64 (seeds and counts never wrap)."""
        problems = []
        for section in SECTIONS:
            values = getattr(self, section)
            for f in dataclasses.fields(values):
                value, key = getattr(values, f.name), f"{section}.{f.name}"
                if isinstance(value, float) and not math.isfinite(value):
                    problems.append(f"{key} = {value} must be a finite number")
                elif isinstance(value, int) and not isinstance(value, bool) and not -INT64 <= value < INT64:
                    problems.append(f"{key} = {shown(value, 40)} is out of range (|value| < 2**63)")
                elif isinstance(value, list) and any(isinstance(v, int) and not -INT64 <= v < INT64 for v in value):
                    problems.append(f"{key} = {shown(value, 40)}: a size is out of range (|value| < 2**63)")
        return problems

    def to_dict(self) -> dict[str, dict[str, Any]]:
        return dataclasses.asdict(self)

    def to_toml(self) -> str:
        """The resolved config as TOML text (loads back to an equal Config)."""
        lines = []
        for section, values in self.to_dict().items():
            lines.append(f"[{section}]")
            lines += [f"{key} = {_toml_value(value)}" for key, value in values.items()]
            lines.append("")
        return "\n".join(lines)


SECTIONS = {f.name: f.default_factory for f in dataclasses.fields(Config)}


def _fields(section: str) -> dict[str, dataclasses.Field]:
    return {f.name: f for f in dataclasses.fields(SECTIONS[section]())}


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(value)


def _coerce(key: str, value: Any, annotation: Any) -> Any:
    """Check ``value`` against a field annotation; ints are accepted for floats."""
    origin = typing.get_origin(annotation) or annotation
    if origin is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if origin is list:
        (item,) = typing.get_args(annotation) or (Any,)
        if isinstance(value, list) and all(isinstance(v, item) and not isinstance(v, bool) for v in value):
            return list(value)
    elif origin in (int, str, dict, bool) and isinstance(value, origin) and not (
        origin is int and isinstance(value, bool)
    ):
        return value
    elif origin is float and isinstance(value, float):
        return value
    if origin is list:
        (item,) = typing.get_args(annotation) or (Any,)
        name = f"a list of {getattr(item, '__name__', item)}"
        if isinstance(value, list):
            wrong = next(v for v in value if not isinstance(v, item) or isinstance(v, bool))
            raise ConfigError(f"{key} = {shown(value)}: expected {name}, got an item {shown(wrong, 30)} "
                              f"({type(wrong).__name__})")
    else:
        name = {"dict": "a table", "str": "a string", "bool": "true or false"}.get(
            getattr(annotation, "__name__", ""), getattr(annotation, "__name__", str(annotation)))
    raise ConfigError(f"{key} = {shown(value)}: expected {name}, got {type(value).__name__}")


def _resolve_key(key: str) -> tuple[str, str]:
    """'agent.noise' or a unique bare 'noise' -> ('agent', 'noise')."""
    if "." in key:
        section, name = key.split(".", 1)
        if section not in SECTIONS:
            raise ConfigError(f"unknown config section '{cut(section, 40)}' in '{cut(key)}'"
                              f"{did_you_mean(section, SECTIONS)}")
        if name not in _fields(section):
            raise ConfigError(f"unknown config key '{cut(key)}'{did_you_mean(name, _fields(section))}")
        return section, name
    owners = [s for s in SECTIONS if key in _fields(s)]
    if len(owners) == 1:
        return owners[0], key
    every = [f"{s}.{n}" for s in SECTIONS for n in _fields(s)]
    if owners:
        raise ConfigError(f"config key '{key}' is ambiguous: use one of {', '.join(f'{s}.{key}' for s in owners)}")
    bare = [n for s in SECTIONS for n in _fields(s)]
    raise ConfigError(f"unknown config key '{cut(key)}'{did_you_mean(key, every + bare)}")


def parse_value(text: str) -> Any:
    """A --set value: TOML syntax (numbers, booleans, lists, inline tables) or a bare string
    (surrounding blanks dropped)."""
    text = text.strip()
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def from_dict(data: dict[str, Any], source: str = "config") -> Config:
    """Build a Config from nested ``{section: {key: value}}``, checking every key and type."""
    config = Config()
    for section, values in data.items():
        if section not in SECTIONS:
            owners = [s for s in SECTIONS if section in _fields(s)]
            if owners and not isinstance(values, dict):
                raise ConfigError(f"{source}: key '{section}' is outside a section: put it under "
                                  + " or ".join(f"[{s}]" for s in owners))
            raise ConfigError(f"{source}: unknown section [{cut(section, 40)}]{did_you_mean(section, SECTIONS)}")
        if not isinstance(values, dict):
            what = "an array of tables ([[...]])" if isinstance(values, list) else shown(values, 40)
            raise ConfigError(f"{source}: [{section}] must be a table, got {what}")
        for key, value in values.items():
            set_value(config, f"{section}.{key}", value, source)
    return config


def set_value(config: Config, key: str, value: Any, source: str = "--set") -> None:
    """Set one dotted (or unique bare) key, checking its type."""
    try:
        section, name = _resolve_key(key)
    except ConfigError as err:
        raise ConfigError(f"{source}: {err}") from None
    hints = typing.get_type_hints(SECTIONS[section])
    try:
        coerced = _coerce(f"{section}.{name}", value, hints[name])
    except ConfigError as err:
        raise ConfigError(f"{source}: {err}") from None
    setattr(getattr(config, section), name, coerced)


def load_config(path: str | Path | None = None, overrides: list[str] = ()) -> Config:
    """Read a TOML file (or the defaults) and apply ``key=value`` overrides; validate."""
    data: dict[str, Any] = {}
    source = "defaults"
    if path is not None:
        path = Path(path)
        source = cut(path)
        data = _read_toml(path)
    config = from_dict(data, source)
    for item in overrides:
        key, sep, text = item.partition("=")
        if not sep:
            raise ConfigError(f"--set {shown(item)}: expected key=value")
        set_value(config, key.strip(), parse_value(text.strip()))
    return config.validate()


def _read_toml(path: Path) -> dict[str, Any]:
    """The tables of a TOML config file; ConfigError naming the file for anything else."""
    name = cut(path)
    if not path.exists():
        raise ConfigError(f"config file not found: {name}")
    if path.is_dir():
        raise ConfigError(f"{name}: is a directory, not a config file")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError(f"{name}: not a TOML config file (not UTF-8 text: byte {err.start})") from None
    except OSError as err:
        raise ConfigError(f"{name}: cannot read it: {err.strerror or err}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{name}: invalid TOML: {err}") from None
    if not data:
        raise ConfigError(f"{name}: no settings in it (empty config; leave the file out to use the defaults)")
    return data


def field_docs(section: str) -> list[tuple[str, Any, str]]:
    """(key, default, docstring) of every key of a section, in order (the docstrings are read from
    the source: dataclasses keep none)."""
    import ast
    import inspect

    cls = SECTIONS[section]
    body = ast.parse(inspect.getsource(cls)).body[0].body
    notes = {node.target.id: inspect.cleandoc(nxt.value.value) for node, nxt in zip(body, body[1:])
             if isinstance(node, ast.AnnAssign) and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant)}
    defaults = dataclasses.asdict(cls())
    return [(key, defaults[key], notes.get(key, "")) for key in defaults]


def config_table(section: str) -> str:
    """README.md's table of a section: key, default (TOML) and meaning (the first paragraph of the
    key's docstring)."""
    rows = [f"**[{section}]**", "", "| key | default | meaning |", "|---|---|---|"]
    for key, default, doc in field_docs(section):
        meaning = " ".join(doc.split("\n\n")[0].split())
        rows.append(f"| `{key}` | `{_toml_value(default)}` | {meaning} |")
    return "\n".join(rows) + "\n"


def config_tables() -> str:
    """The four tables of README.md's Configuration section, as Markdown."""
    return "\n".join(config_table(section) for section in SECTIONS)

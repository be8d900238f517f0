"""Named exceptions for user input. The CLI turns each into one line and exit code 2."""


class ExarlError(Exception):
    """Base class of every error exarl reports to the user without a traceback."""


class ConfigError(ExarlError, ValueError):
    """A configuration key, value or file is wrong; the message names it and the fix."""


class EnvError(ExarlError, ValueError):
    """An environment id is unknown or the environment is unsupported."""


class RunDirError(ExarlError, FileNotFoundError):
    """A run directory, checkpoint or policy file is missing or corrupt."""


class AllCandidatesFailed(ExarlError, RuntimeError):
    """Every candidate of an iteration returned a non-finite return."""


class NonFiniteUpdate(ExarlError, FloatingPointError):
    """An update would make theta or the observation statistics non-finite (the state is kept)."""


def cut(text: str, limit: int = 80) -> str:
    """``text`` for a message, cut to about ``limit`` characters (a 100 KB value is not echoed whole)."""
    text = str(text)
    if len(text) <= limit:
        return text
    size = f" ({len(text):,} characters)"
    return f"{text[:max(limit - 13 - len(size), 10)]}…{text[-12:]}{size}"


def shown(value, limit: int = 80) -> str:
    """``repr(value)``, cut like :func:`cut`."""
    return cut(repr(value), limit)

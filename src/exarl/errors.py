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

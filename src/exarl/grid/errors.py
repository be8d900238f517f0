"""Named exceptions of the grid package.

Every error that comes from user input names its culprit: the file, the line and the
record for case data; the bus and the size of the mismatch for a power flow; the operating
point for a scenario. Each derives from :class:`exarl.errors.ExarlError`, so the CLI
reports it as one line and exit code 2, and from the built-in exception callers caught
before (``ValueError``, ``KeyError``, ``RuntimeError``). Like every ``ExarlError``, each
can be made from its message alone (``type(err)(message)``: the CLI does so to add a note).
"""

from __future__ import annotations

from exarl.errors import ExarlError

__all__ = ["GridError", "CaseError", "CaseLookupError", "ScenarioError", "PowerFlowError"]


class GridError(ExarlError):
    """Base class of the grid package's errors."""

    def prefixed(self, prefix: str) -> GridError:
        """The same error (same class and attributes) with ``"prefix: "`` before its message,
        to say where it happened (``"scenario 3"``) as it propagates."""
        new = type(self).__new__(type(self))
        new.__dict__.update(self.__dict__)
        new.args = (f"{prefix}: {self}",)
        return new


class CaseError(GridError, ValueError):
    """A malformed or unsupported record in a case file (PSS/E raw/dyr or our JSON), or
    dynamic data the simulator cannot set up.

    The message reads ``"FILE:LINE: record 'GENROU' at bus 30: <what is wrong>"``.
    """

    def __init__(self, message: str, *, source: str | None = None, record: str | None = None):
        self.source = source
        self.record = record
        parts = []
        if source:
            parts.append(f"{source}:")
        if record:
            parts.append(f"record {record}:")
        parts.append(message)
        super().__init__(" ".join(parts))


class CaseLookupError(GridError, KeyError):
    """A bus, generator or load that the case does not have (``case.bus_index(9999)``).

    A ``KeyError`` whose ``str`` is the message itself (not its ``repr``, as ``KeyError``'s).
    """

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class ScenarioError(GridError, ValueError):
    """A scenario the case cannot take: an operating point that scales a bus the case does
    not have or that has no load, or gives the motors more than a bus's load."""


class PowerFlowError(GridError, RuntimeError):
    """The Newton-Raphson power flow did not converge.

    Attributes
    ----------
    max_mismatch : float
        Largest absolute power mismatch at the last iterate (pu on the case base).
    bus : int or None
        Bus number where it occurs.
    iterations : int or None
        Iterations done.
    """

    def __init__(self, message: str, *, max_mismatch: float = float("nan"), bus: int | None = None,
                 iterations: int | None = None):
        self.max_mismatch = max_mismatch
        self.bus = bus
        self.iterations = iterations
        super().__init__(message)

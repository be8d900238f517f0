"""Named exceptions of the grid package.

Every error that comes from user input names its culprit: the file, the line and the
record for case data; the bus and the size of the mismatch for a power flow.
"""

from __future__ import annotations

__all__ = ["CaseError", "PowerFlowError"]


class CaseError(ValueError):
    """A malformed or unsupported record in a case file (PSS/E raw/dyr or our JSON).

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


class PowerFlowError(RuntimeError):
    """The Newton-Raphson power flow did not converge.

    Attributes
    ----------
    max_mismatch : float
        Largest absolute power mismatch at the last iterate (pu on the case base).
    bus : int
        Bus number where it occurs.
    iterations : int
        Iterations done.
    """

    def __init__(self, message: str, *, max_mismatch: float, bus: int, iterations: int):
        self.max_mismatch = max_mismatch
        self.bus = bus
        self.iterations = iterations
        super().__init__(message)

"""Kinds of job a workflow runs, and how a task of one is named in messages."""

TRAIN, EVAL, STOP = 0, 1, 2
"""Training candidates of an agent's job spec; evaluation episodes of theta; stop serving."""


def describe_task(kind: int, start: int, stop: int) -> str:
    """A task in words: ``candidates 4..7`` or ``evaluation episodes 0..4``."""
    what = "candidates" if kind == TRAIN else "evaluation episodes"
    return f"{what} {start}..{stop - 1}"

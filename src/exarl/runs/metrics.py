"""A run's metrics: ``metrics.csv`` (one row per iteration) and ``timing.csv`` (one row per
iteration and MPI rank), appended as the run goes, read back leniently, cut back on resume."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from exarl.errors import RunDirError, cut
from exarl.files import atomic_write

METRICS = [
    "iteration", "env_steps", "wall_time_s", "return_mean", "return_max", "return_std", "top_return",
    "eval_return", "eval_std", "step_size", "noise", "step_norm", "bad_candidates",
    "rollout_s", "update_s", "eval_s", "comm_s", "idle_s", "utilization",
]
"""Columns of metrics.csv; ``eval_return``/``eval_std`` are empty on rows without evaluation.
``comm_s``/``idle_s`` are the learner's, ``utilization`` the actors' mean rollout share of the
iteration's wall time (per rank: timing.csv)."""

TIMING = ["iteration", "rank", "role", "tasks", "rollout_s", "env_s", "comm_s", "idle_s", "update_s", "utilization"]
"""Columns of timing.csv: one row per iteration and rank (seconds; ``env_s`` the part of the
rollouts spent inside the env — the simulation; utilization = rollout / wall)."""


class MetricsLog:
    """metrics.csv and timing.csv of the run directory ``directory``."""

    def __init__(self, directory: Path):
        self.metrics_path = directory / "metrics.csv"
        self.timing_path = directory / "timing.csv"
        self._appending: dict[Path, io.TextIOBase] = {}  # open while a run appends

    def start(self) -> None:
        """A new metrics.csv holding the header alone."""
        atomic_write(self.metrics_path, (",".join(METRICS) + "\n").encode())

    def _append(self, path: Path, text: str) -> None:
        """Append ``text`` to ``path`` and flush (a kill loses nothing written). The file stays open
        between calls (one write per iteration, not an open and a close) until :meth:`close`."""
        f = self._appending.get(path)
        if f is None or f.closed:
            f = self._appending[path] = open(path, "a")
        f.write(text)
        f.flush()

    def close(self) -> None:
        """Close the files kept open for appending (before they are rewritten, or at the end of a run)."""
        for f in self._appending.values():
            f.close()
        self._appending = {}

    def append(self, row: dict) -> None:
        """One iteration's row (columns :data:`METRICS`; others ignored, missing ones empty)."""
        line = io.StringIO()
        csv.DictWriter(line, METRICS, extrasaction="ignore").writerow(
            {k: ("" if row.get(k) is None else row[k]) for k in METRICS})
        self._append(self.metrics_path, line.getvalue())

    def append_timing(self, rows: list[dict]) -> None:
        """One iteration's rows of timing.csv, one per rank (the header first in a new file)."""
        out = io.StringIO()
        writer = csv.writer(out)
        if self.timing_path not in self._appending and not self.timing_path.exists():
            writer.writerow(TIMING)
        writer.writerows([f"{row[k]:.6f}" if isinstance(row[k], float) else row[k] for k in TIMING] for row in rows)
        self._append(self.timing_path, out.getvalue())

    def rows(self) -> list[dict[str, float | None]]:
        """Rows of metrics.csv as floats (None for empty cells); malformed rows are skipped."""
        if not self.metrics_path.is_file():
            raise RunDirError(f"{cut(self.metrics_path.parent)}: no metrics.csv")
        rows = []
        try:
            with open(self.metrics_path, newline="") as f:
                for raw in csv.DictReader(f):
                    try:
                        row = {k: (float(v) if v not in ("", None) else None) for k, v in raw.items() if k}
                    except (TypeError, ValueError):
                        continue
                    if all(row.get(k) is not None for k in ("iteration", "env_steps", "return_mean")):
                        rows.append(row)
        except (OSError, UnicodeDecodeError, csv.Error) as err:
            raise RunDirError(f"{cut(self.metrics_path)}: not a readable metrics file ({err})") from None
        return rows

    def timing(self) -> list[dict]:
        """Rows of timing.csv (numbers as floats, role as text); [] if there is none."""
        if not self.timing_path.is_file():
            return []
        with open(self.timing_path, newline="") as f:
            return [{k: (v if k == "role" else float(v)) for k, v in row.items()} for row in csv.DictReader(f)]

    def truncate(self, iteration: int) -> None:
        """Keep only rows up to ``iteration`` (after resuming from that checkpoint)."""
        self.close()
        keep = [",".join(METRICS)]
        if self.metrics_path.is_file():  # a missing or damaged file: its unreadable rows are lost
            with open(self.metrics_path, newline="", errors="replace") as f:
                reader = csv.reader(f)
                next(reader, None)
                for cells in reader:
                    try:
                        if len(cells) == len(METRICS) and int(float(cells[0])) <= iteration:
                            keep.append(",".join(cells))
                    except (ValueError, OverflowError):
                        continue
        atomic_write(self.metrics_path, ("\n".join(keep) + "\n").encode())
        if self.timing_path.is_file():
            rows = []
            with open(self.timing_path, newline="", errors="replace") as f:
                for row in csv.DictReader(f):
                    try:
                        if int(float(row["iteration"])) <= iteration and None not in row.values():
                            rows.append(row)
                    except (TypeError, ValueError, OverflowError, KeyError):  # a row cut short by a kill
                        continue
            out = io.StringIO()
            writer = csv.DictWriter(out, TIMING)
            writer.writeheader()
            writer.writerows(rows)
            atomic_write(self.timing_path, out.getvalue().encode())

"""The grid package stays readable: no function (or method) over 80 lines, docstring included."""

from __future__ import annotations

import ast
from pathlib import Path

GRID = Path(__file__).resolve().parents[2] / "src" / "exarl" / "grid"
MAX_LINES = 80


def function_lengths(root: Path = GRID) -> list[tuple[int, str]]:
    """``(lines, "file:line name")`` of every function under ``root``, longest first."""
    out = []
    for path in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                first = min([node.lineno] + [d.lineno for d in node.decorator_list])
                out.append((node.end_lineno - first + 1, f"{path.relative_to(root)}:{node.lineno} {node.name}"))
    return sorted(out, reverse=True)


def test_no_function_over_80_lines():
    lengths = function_lengths()
    assert len(lengths) > 100                                   # the walk found the package
    too_long = [f"{where} ({n} lines)" for n, where in lengths if n > MAX_LINES]
    assert not too_long, too_long

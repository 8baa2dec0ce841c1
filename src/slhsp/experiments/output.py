"""The files an experiment writes: CSV (every number), Markdown (the table), written atomically."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path

from slhsp.evaluation.report import write_text


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """A GitHub Markdown table, one line per row."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]


def write_csv(path: Path, header: Sequence[str], rows: Sequence[Sequence[object]]) -> Path:
    """Write a CSV file atomically."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    write_text(path, buffer.getvalue())
    return path


def write_markdown(path: Path, lines: Sequence[str]) -> Path:
    """Write Markdown lines atomically (one trailing newline)."""
    write_text(path, "\n".join(lines).rstrip() + "\n")
    return path


def number(value: float | None, digits: int = 1) -> str:
    """A figure as text ("-" when missing)."""
    if value is None or value != value:  # None or nan
        return "-"
    return f"{value:.{digits}f}"

"""The file names of a run's ``--out`` directory and the readers of its CSVs.

Kept apart from the writer (results.py) so that the readers — plots.py, the experiment summary, tests —
depend on the files only, and results.py can call plots.py without an import cycle.

``iter_timeseries`` streams a CSV block by block (pyarrow's streaming CSV reader: about ``block_bytes`` of
text, a few thousand rows, at a time), so a reader that reduces the rows (plots, flight-safety figures)
needs memory for one block whatever the run's length. ``load_timeseries`` gathers the blocks into whole
columns, for what needs them all (tests, short runs).
"""
from __future__ import annotations

from pathlib import Path
from typing import Iterator

import numpy as np

__all__ = ["ESTIMATES_FILE", "TIMESERIES_FILE", "LINK_FILE", "RUNLOG_FILE", "META_FILE", "load_timeseries",
           "iter_timeseries", "count_rows", "read_header"]

ESTIMATES_FILE = "estimates.json"
TIMESERIES_FILE = "timeseries.csv"
LINK_FILE = "link.csv"
RUNLOG_FILE = "run.log"
META_FILE = "meta.json"
BLOCK_BYTES = 1 << 20
_TAIL_BYTES = 1 << 16


def read_header(path, columns: tuple[str, ...] | None = None) -> tuple[str, ...]:
    """The CSV's column names; ValueError if it has none or (``columns`` given) they differ."""
    path = Path(path)
    with open(path, "rb") as f:
        first = f.readline()
    if not first.rstrip(b"\n"):
        raise ValueError(f"{path}: no header")
    header = tuple(first.rstrip(b"\n").decode("utf-8").split(","))
    if columns is not None and header != tuple(columns):
        raise ValueError(f"{path}: header {header} does not match the expected columns")
    return header


def _torn_tail(path: Path) -> tuple[int, bytes]:
    """(number of newline-terminated lines, the text after the last newline): what an abrupt stop left."""
    lines = 0
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(BLOCK_BYTES), b""):
            lines += chunk.count(b"\n")
        size = f.tell()
        f.seek(max(0, size - _TAIL_BYTES))
        tail = f.read()
    return lines, tail[tail.rfind(b"\n") + 1:]


def iter_timeseries(path, columns: tuple[str, ...] | None = None, *, block_bytes: int = BLOCK_BYTES,
                    memory_pool=None) -> Iterator[dict[str, np.ndarray]]:
    """timeseries.csv (or link.csv) as {column: float64 array} blocks of consecutive rows, in file order.

    pyarrow reads the file natively (its buffers, not Python's; ``memory_pool``: the pool they come from,
    default pyarrow's). Tolerates an abrupt stop as ``load_timeseries`` does: the text after the last newline
    and a last line with the wrong field count are left out; a wrong field count elsewhere is an error."""
    import pyarrow as pa
    import pyarrow.csv as pcsv

    path = Path(path)
    header = read_header(path, columns)
    n_lines, torn = _torn_tail(path)        # line k of the file ends at its k-th newline; the header is line 1
    if n_lines == 0:                         # a header cut before its newline: no row
        return

    def last_line_only(row) -> str:
        return "skip" if row.number >= n_lines else "error"

    conv = pcsv.ConvertOptions(column_types={c: pa.float64() for c in header}, null_values=[],
                               strings_can_be_null=False, quoted_strings_can_be_null=False)
    reader = pcsv.open_csv(pa.OSFile(str(path)),
                           read_options=pcsv.ReadOptions(block_size=block_bytes, use_threads=False),
                           parse_options=pcsv.ParseOptions(invalid_row_handler=last_line_only),
                           convert_options=conv, memory_pool=memory_pool)
    drop_last = bool(torn) and torn.count(b",") == len(header) - 1   # a torn line that still parsed
    held = None
    for batch in reader:
        if held is not None and held.num_rows:
            yield {name: held.column(i).to_numpy() for i, name in enumerate(header)}
        held = batch
    if held is not None:
        if drop_last:
            held = held.slice(0, held.num_rows - 1)
        if held.num_rows:
            yield {name: held.column(i).to_numpy() for i, name in enumerate(header)}


def count_rows(path) -> int:
    """Number of data lines (newline-terminated, after the header), read in blocks."""
    n = 0
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(BLOCK_BYTES), b""):
            n += chunk.count(b"\n")
    return max(0, n - 1)


def load_timeseries(path, columns: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
    """Read timeseries.csv (or link.csv) into {column: float64 array}.

    Tolerates an abrupt stop: a last line without its newline, or with the wrong field count, is dropped.
    If ``columns`` is given the header must equal it.
    """
    header = read_header(path, columns)
    parts: dict[str, list[np.ndarray]] = {name: [] for name in header}
    for block in iter_timeseries(path, columns):
        for name in header:
            parts[name].append(block[name])
    return {name: np.concatenate(p) if p else np.empty(0) for name, p in parts.items()}

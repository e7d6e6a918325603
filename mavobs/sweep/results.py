"""RESULTS of a sweep: one row per case, CSV or Parquet by the file's extension, written as the
cases finish and read back for ``--resume`` and ``--report``.

CSV: a header, then each row appended and flushed when its case ends (floats as Python's
shortest round-trip form, so a value read back is the value written); a row cut short by a
kill (no final newline) is dropped when the file is opened again. Parquet cannot be appended
to (its footer is written last), so the rows go to a CSV journal beside it
(``RESULTS.parquet.journal.csv``, flushed per row, as above) and the Parquet file is rewritten
whole from its rows plus the journal's (to a temporary file, then renamed: it is valid at
every instant) every ``PARQUET_EVERY_S`` and when the sweep ends or is interrupted; the journal
is removed once its rows are in the Parquet file. Parquet needs pyarrow.
"""

from __future__ import annotations

import csv
import math
import os
import time
from pathlib import Path

from mavobs.errors import UserError
from mavobs.sweep.casemetrics import METRICS, TAIL

FORMATS = (".csv", ".parquet")
PARQUET_EVERY_S = 30.0
#: columns before the axes and between the axes and the metrics
HEAD = ("case_id",)
MID = ("seed", "status")
#: columns whose values are numbers in every row
FLOAT_COLUMNS = frozenset(METRICS) | {"wall_s"}
INT_COLUMNS = frozenset({"seed", "n_faults"})


def columns(axes) -> list[str]:
    return [*HEAD, *axes, *MID, *METRICS, *TAIL]


def check_path(path: str | Path) -> Path:
    p = Path(path)
    if p.suffix.lower() not in FORMATS:
        raise UserError(f"{p}: RESULTS must end in .csv or .parquet")
    if p.suffix.lower() == ".parquet":
        _pyarrow()
    if p.is_dir():
        raise UserError(f"{p}: is a directory")
    if not p.parent.is_dir():
        raise UserError(f"{p}: its folder {p.parent} does not exist")
    return p


def _pyarrow():
    try:
        import pyarrow
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        raise UserError("Parquet needs pyarrow (pip install pyarrow), or write a .csv") from None
    return pyarrow


def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _parse(col: str, text: str):
    if col in INT_COLUMNS:
        return int(text)
    if col in FLOAT_COLUMNS:
        return float(text) if text != "" else math.nan
    if col in ("case_id", "status", "faults"):
        return text
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def _read_csv(path: Path) -> tuple[list[str], list[dict], int]:
    """(header, rows, byte length of the complete lines): a last line without its newline
    (a row being written when the process was killed) is left out."""
    raw = path.read_bytes()
    end = raw.rfind(b"\n") + 1
    text = raw[:end].decode("utf-8", errors="replace")
    lines = text.splitlines()
    if not lines:
        return [], [], 0
    reader = csv.reader(lines)
    header = next(reader)
    rows = []
    for i, rec in enumerate(reader, start=2):
        if len(rec) != len(header):
            raise UserError(f"{path}: line {i} has {len(rec)} fields, the header {len(header)}: "
                            "not a sweep's RESULTS")
        try:
            rows.append({c: _parse(c, v) for c, v in zip(header, rec)})
        except ValueError:
            raise UserError(f"{path}: line {i} is not a sweep row (a number is not one)") from None
    return header, rows, end


def read_rows(path: str | Path) -> list[dict]:
    """Every row of a RESULTS file (a Parquet file with its journal, if one is left)."""
    p = Path(path)
    parquet = p.suffix.lower() == ".parquet"
    if not p.is_file() and not (parquet and journal_of(p).is_file()):
        raise UserError(f"{p}: no such file")
    if parquet:
        rows = _read_parquet(p) if p.is_file() else []
        j = journal_of(p)
        if j.is_file():
            _, more, _ = _read_csv(j)
            rows += more
        return rows
    header, rows, _ = _read_csv(p)
    if "case_id" not in header:
        raise UserError(f"{p}: no case_id column: not a sweep's RESULTS")
    return rows


def _read_parquet(p: Path) -> list[dict]:
    pa = _pyarrow()
    try:
        table = pa.parquet.read_table(p)
    except Exception as exc:       # pyarrow raises its own ArrowInvalid etc.
        raise UserError(f"{p}: not a readable Parquet file ({type(exc).__name__})") from None
    if "case_id" not in table.column_names:
        raise UserError(f"{p}: no case_id column: not a sweep's RESULTS")
    return table.to_pylist()


def journal_of(p: Path) -> Path:
    return p.with_name(p.name + ".journal.csv")


class ResultsWriter:
    """Rows of one sweep into ``path`` (see module docstring). ``resume``: the file may exist
    (its columns must be these); its case_ids are :attr:`done`. Without it an existing file is
    refused (nothing is overwritten)."""

    def __init__(self, path: str | Path, cols: list[str], resume: bool):
        self.path = check_path(path)
        self.cols = list(cols)
        self.parquet = self.path.suffix.lower() == ".parquet"
        self.done: set[str] = set()
        self._rows: list[dict] = []        # Parquet: every row, for the rewrites
        self._last_flush = time.monotonic()
        self._dirty = False
        csv_path = journal_of(self.path) if self.parquet else self.path
        exists = self.path.exists() or csv_path.exists()
        self.created = not exists
        self.written = 0
        if exists and not resume:
            raise UserError(f"{self.path}: exists; --resume completes it, or choose another "
                            "--out (nothing was overwritten)")
        if self.parquet and self.path.exists():
            self._rows = _read_parquet(self.path)
            self._check_columns(list(self._rows[0]) if self._rows else self.cols, self.path)
        keep = 0
        if csv_path.exists():
            header, rows, keep = _read_csv(csv_path)
            if header:
                self._check_columns(header, csv_path)
            self._rows += rows if self.parquet else []
            self.done |= {r["case_id"] for r in rows}
        self.done |= {r["case_id"] for r in self._rows}
        try:
            if csv_path.exists() and keep:
                with open(csv_path, "r+b") as fh:
                    fh.truncate(keep)      # a row cut short by a kill goes
                self._fh = open(csv_path, "a", newline="")
            else:
                self._fh = open(csv_path, "w", newline="")
                csv.writer(self._fh).writerow(self.cols)
                self._fh.flush()
        except OSError as exc:
            raise UserError(f"{csv_path}: cannot write ({exc.strerror or exc})") from None
        self._csv = csv.writer(self._fh)
        self._csv_path = csv_path

    def _check_columns(self, header: list[str], where: Path) -> None:
        if list(header) != self.cols:
            raise UserError(f"{where}: its columns are not this sweep's (another sweep file, or "
                            "a changed grid): write to another --out")

    def write(self, row: dict) -> None:
        """Append one row (and flush it to the OS); a case already written is not written again."""
        cid = row["case_id"]
        if cid in self.done:
            return
        self._csv.writerow([_fmt(row.get(c)) for c in self.cols])
        self._fh.flush()
        self.done.add(cid)
        self.written += 1
        if self.parquet:
            self._rows.append({c: row.get(c) for c in self.cols})
            self._dirty = True
            if time.monotonic() - self._last_flush > PARQUET_EVERY_S:
                self._write_parquet()

    def _write_parquet(self) -> None:
        pa = _pyarrow()
        tmp = self.path.with_name(f".{self.path.name}.tmp")
        table = pa.Table.from_pylist([{c: r.get(c) for c in self.cols} for r in self._rows])
        if not self._rows:
            table = pa.table({c: pa.array([], type=pa.string()) for c in self.cols})
        pa.parquet.write_table(table, tmp)
        os.replace(tmp, self.path)
        self._last_flush = time.monotonic()
        self._dirty = False

    def close(self) -> None:
        """Flush everything; a Parquet file is rewritten with every row and its journal removed.
        A file this writer created and wrote no row to is removed (a sweep that stopped before
        its first case ended leaves nothing behind; --resume or a new run starts afresh)."""
        fh = getattr(self, "_fh", None)
        if fh is None:
            return
        fh.close()
        self._fh = None
        if self.created and not self.written:
            self._csv_path.unlink(missing_ok=True)
            return
        if self.parquet:
            if self._dirty or not self.path.exists():
                self._write_parquet()
            self._csv_path.unlink(missing_ok=True)

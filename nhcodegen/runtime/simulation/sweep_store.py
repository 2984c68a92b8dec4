"""A sweep's results on disk while it runs, so that a killed sweep can be resumed.

The folder holds ``manifest.json`` (the sweep's identity: the scenario's name and a digest of its
content, the number of samples, the seed, the chunk size and a digest of the drawn parameters) and
``sweep.csv`` (a header, then the rows of every finished chunk, appended, flushed and fsync'ed as each
chunk finishes, in the order the chunks finish; floats are written with ``repr`` so a row read back
is the row that was computed, bit for bit). A sweep killed at any moment loses at most the chunks in
flight: a torn last line, or a chunk of which only some rows reached the disk, is dropped and
recomputed when the sweep is resumed. ``sweep.csv.sha256`` holds a checksum of every row (keyed by the
sweep's identity): a row edited by hand is not trusted, and its chunk is recomputed. A resume whose
identity differs from the manifest's stops with one line naming the first difference.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
from pathlib import Path
from typing import Any

from nhcodegen.errors import NhcodegenError

MANIFEST = "manifest.json"
TABLE = "sweep.csv"
SUMS = "sweep.csv.sha256"  # one "run digest" line per row of TABLE: a row without its digest is recomputed
LOCK = ".lock"
FORMAT = 1
TEXT_COLUMNS = ("status", "reason")

# identity keys in the order they are compared, with how a mismatch is named
_IDENTITY = (("scenario", "scenario"), ("scenario_digest", "scenario content"), ("samples", "--samples"),
             ("seed", "--seed"), ("chunk", "--chunk"), ("draws_digest", "parameter draws"))


class SweepStoreError(NhcodegenError):
    """A progress folder that does not belong to this sweep, or cannot be read or written."""


def format_value(v) -> str:
    """A table cell: floats exactly (repr), everything else as text."""
    return repr(float(v)) if isinstance(v, float) else str(v)


def table_text(columns: list[str], rows: list[dict], header: bool) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    if header:
        w.writerow(columns)
    for r in rows:
        w.writerow([format_value(r[c]) for c in columns])
    return buf.getvalue()


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename: readers see the old or the new file."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with tmp.open("w", newline="") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def row_digest(identity: dict, cells: list[str]) -> str:
    """The checksum of one row's cells, keyed by the sweep's identity (a row edited by hand, or copied
    from another sweep, does not match and is recomputed on --resume)."""
    h = hashlib.sha256(json.dumps([identity.get("scenario_digest"), identity.get("draws_digest"), cells]).encode())
    return h.hexdigest()[:32]


def _parse_row(columns: list[str], cells: list[str]) -> dict | None:
    if len(cells) != len(columns):
        return None
    row = {}
    try:
        for c, v in zip(columns, cells, strict=True):
            row[c] = int(v) if c == "run" else v if c in TEXT_COLUMNS else float(v)
    except ValueError:
        return None
    return row


def read_manifest(folder: Path) -> dict | None:
    """The manifest of ``folder``, None when there is none; a SweepStoreError when it is unreadable."""
    path = Path(folder) / MANIFEST
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SweepStoreError(f"{path}: not a readable sweep manifest ({exc.__class__.__name__}); "
                              f"remove {folder} to start the sweep again") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise SweepStoreError(f"{path}: not a sweep manifest of this nhcodegen (format {FORMAT}); "
                              f"remove {folder} to start the sweep again")
    return data


def mismatch(stored: dict, identity: dict) -> str | None:
    """The first difference between a stored identity and this sweep's, in words; None when they agree."""
    for key, label in _IDENTITY:
        a, b = stored.get(key), identity.get(key)
        if a != b:
            if key.endswith("digest"):
                return f"a different {label} (digest {str(a)[:12]}, now {str(b)[:12]})"
            return f"{label} {a} (this command: {b})"
    return None


class SweepStore:
    """The progress folder of one sweep: open (or resume), append finished chunks, read back the rows."""

    def __init__(self, folder, identity: dict, columns: list[str], resume: bool) -> None:
        self.folder = Path(folder)
        self.identity = {"format": FORMAT, **identity}
        self.columns = list(columns)
        self.table = self.folder / TABLE
        self.sums = self.folder / SUMS
        self._fh: Any = None
        self._sums: Any = None
        self._lock: Any = None
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            self._take_lock()
            self.rows = self._open(resume)
        except OSError as exc:
            self.close()
            raise SweepStoreError(f"sweep progress folder {self.folder}: {exc.strerror or exc}") from None
        except BaseException:
            self.close()
            raise

    def _take_lock(self) -> None:
        """One sweep at a time per folder: an exclusive lock that the system drops when the process dies."""
        try:
            import fcntl
        except ImportError:  # not POSIX: no lock
            return
        self._lock = (self.folder / LOCK).open("a")
        try:
            fcntl.flock(self._lock.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._lock.close()
            self._lock = None
            raise SweepStoreError(f"another sweep is writing to {self.folder}; wait for it to end") from None

    def _open(self, resume: bool) -> dict[int, dict]:
        stored = read_manifest(self.folder)
        rows: dict[int, dict] = {}
        if stored is not None and resume:
            why = mismatch(stored, self.identity)
            if why is not None:
                raise SweepStoreError(f"--resume: the sweep in {self.folder} was started with {why}; "
                                      f"use the same options, or remove {self.folder} to start again")
            rows = self._read_rows()
        self._keep_complete_chunks(rows)
        write_atomic(self.folder / MANIFEST, json.dumps({**self.identity, "complete": False}, indent=2) + "\n")
        ordered = sorted(rows.values(), key=lambda r: r["run"])
        write_atomic(self.table, table_text(self.columns, ordered, header=True))
        write_atomic(self.sums, self._sums_text(ordered))
        self._fh = self.table.open("a", newline="")
        self._sums = self.sums.open("a")
        return rows

    def _sums_text(self, rows: list[dict]) -> str:
        out = []
        for r in rows:
            cells = next(csv.reader(io.StringIO(table_text(self.columns, [r], header=False))))
            out.append(f"{r['run']} {row_digest(self.identity, cells)}\n")
        return "".join(out)

    def _read_sums(self) -> dict[int, str]:
        sums: dict[int, str] = {}
        if not self.sums.is_file() or self.sums.is_symlink():
            return sums
        for line in self.sums.read_text(errors="replace").splitlines():
            run, _, digest = line.partition(" ")
            if run.isdigit():
                sums[int(run)] = digest.strip()
        return sums

    def _read_rows(self) -> dict[int, dict]:
        if not self.table.exists():
            return {}
        text = self.table.read_text()
        if not text.endswith("\n"):  # a line torn by the kill
            text = text[: text.rfind("\n") + 1]
        lines = list(csv.reader(io.StringIO(text)))
        if not lines:
            return {}
        if lines[0] != self.columns:
            raise SweepStoreError(f"--resume: {self.table} does not have the columns of this sweep; "
                                  f"remove {self.folder} to start again")
        rows = {}
        n = self.identity["samples"]
        sums = self._read_sums()
        for cells in lines[1:]:
            row = _parse_row(self.columns, cells)
            if row is not None and 0 <= row["run"] < n and sums.get(row["run"]) == row_digest(self.identity, cells):
                rows[row["run"]] = row
        return rows

    def _keep_complete_chunks(self, rows: dict[int, dict]) -> None:
        n, chunk = self.identity["samples"], self.identity["chunk"]
        for k in range(math.ceil(n / chunk)):
            runs = range(k * chunk, min(n, (k + 1) * chunk))
            if not all(j in rows for j in runs):
                for j in runs:
                    rows.pop(j, None)

    def append(self, rows: list[dict]) -> None:
        """Append one finished chunk's rows in one write, flushed and fsync'ed."""
        try:
            self._fh.write(table_text(self.columns, rows, header=False))
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._sums.write(self._sums_text(rows))  # after the rows: a row is trusted only once its sum is there
            self._sums.flush()
            os.fsync(self._sums.fileno())
        except OSError as exc:
            raise SweepStoreError(f"cannot append to {self.table}: {exc.strerror or exc}") from None
        for r in rows:
            self.rows[r["run"]] = r

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        if self._sums is not None:
            self._sums.close()
            self._sums = None
        if self._lock is not None:
            (self.folder / LOCK).unlink(missing_ok=True)
            self._lock.close()
            self._lock = None

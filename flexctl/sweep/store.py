"""Results streamed to disk: one JSON line per sample, written once.

``results.jsonl`` holds one row per finished sample::

    {"id": "...", "index": 3, "status": "ok" | "failed", "params": {...},
     "metrics": {...}, "passed": true | false | null, "reason": null | "...",
     "warnings": ["RuntimeWarning: ...", ...]}

Rows are appended and flushed (``fsync``) as samples finish, so an interrupted sweep
loses at most the line being written; :meth:`ResultStore.open` drops a torn last line (any other
line that is not a row is an error naming the file and the line: resuming would drop the rows after it).
The store refuses a second row for an id it already holds, so a task that Dask ran twice
(a retry after a worker died) is written once.  Rows carry no timings (those go to
``timing.jsonl``), so a resumed sweep gives the same rows as an uninterrupted one.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Iterable, Mapping

from .._json import to_jsonable
from .._validate import _shown
from ..exceptions import DesignError

__all__ = ["ResultStore", "read_rows", "write_parquet", "RESULTS", "TIMING"]

RESULTS = "results.jsonl"
TIMING = "timing.jsonl"


def read_rows(path: str | Path) -> list[dict[str, Any]]:
    """Every complete row of a results file; a torn last line (the one being written when the sweep
    stopped) is ignored.

    Raises
    ------
    DesignError
        A line before the last that is not a row (text that is not UTF-8, JSON that is not an
        object with an ``id``): the file was changed by something other than the sweep, and
        resuming would drop every row after it.
    """
    p = Path(path)
    if not p.exists():
        return []
    rows = []
    lines = p.read_bytes().splitlines(keepends=True)
    for n, line in enumerate(lines, 1):
        try:
            row = json.loads(line.decode("utf-8")) if line.endswith(b"\n") else None
        except (UnicodeDecodeError, json.JSONDecodeError):
            row = None
        if not isinstance(row, dict) or not isinstance(row.get("id"), str):
            if n < len(lines):
                raise DesignError(str(p), f"<line {n}>", _shown(line.decode("utf-8", "replace").rstrip("\n")),
                                  "a results row written by flexctl sweep (a JSON object with an id); remove the "
                                  "line, or start over with --restart")
            break
        rows.append(row)
    return rows


class ResultStore:
    """Append-only JSON-lines store of sweep rows in a folder.

    Use :meth:`open`; then :meth:`write` each finished row; :attr:`done` is the set of
    ids already on disk (they are skipped on resume).
    """

    def __init__(self, folder: Path, rows: list[dict[str, Any]]):
        self.folder = folder
        self.path = folder / RESULTS
        self.rows = rows
        self.done = {r["id"] for r in rows}
        self._fh = open(self.path, "a", encoding="utf-8")
        self._timing = open(folder / TIMING, "a", encoding="utf-8")

    @classmethod
    def open(cls, folder: str | Path, *, retry_failed: bool = False) -> "ResultStore":
        """Open (creating) the store in ``folder``; repair a torn last line.

        With ``retry_failed`` the rows of failed samples are dropped from the file, so
        that those samples run again.
        """
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / RESULTS
        rows = read_rows(path)
        if retry_failed:
            rows = [r for r in rows if r["status"] != "failed"]
        seen: set[str] = set()
        unique = []
        for r in rows:  # a file written by this store never repeats an id; be safe anyway
            if r["id"] not in seen:
                seen.add(r["id"])
                unique.append(r)
        if path.exists() and path.read_bytes() != "".join(_line(r) for r in unique).encode("utf-8"):
            tmp = path.with_suffix(".tmp")
            tmp.write_text("".join(_line(r) for r in unique), encoding="utf-8")
            os.replace(tmp, path)
        return cls(folder, unique)

    def write(self, row: Mapping[str, Any], *, seconds: float | None = None, worker: str | None = None) -> bool:
        """Append ``row`` unless its id is already stored; returns whether it was written."""
        if row["id"] in self.done:
            return False
        clean = to_jsonable(row)
        self._fh.write(_line(clean))
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self.done.add(row["id"])
        self.rows.append(clean)
        if seconds is not None:
            self._timing.write(json.dumps({"id": row["id"], "seconds": seconds, "worker": worker}) + "\n")
            self._timing.flush()
        return True

    def close(self) -> None:
        self._fh.close()
        self._timing.close()

    def __enter__(self) -> "ResultStore":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _line(row: Mapping[str, Any]) -> str:
    return json.dumps(row, sort_keys=True, separators=(",", ":"), allow_nan=False) + "\n"


def write_parquet(rows: Iterable[Mapping[str, Any]], path: str | Path) -> Path:
    """Write rows as a flat Parquet table (columns ``param.*``, ``metric.*``), in sample order."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = sorted(rows, key=lambda r: (r["index"], r["id"]))
    flat = []
    for r in rows:
        d = {"id": r["id"], "index": r["index"], "status": r["status"], "passed": r["passed"],
             "reason": r["reason"]}
        d |= {f"param.{k}": v for k, v in r["params"].items()}
        d |= {f"metric.{k}": v for k, v in r["metrics"].items()}
        flat.append(d)
    columns = sorted({k for d in flat for k in d}, key=lambda k: (k.count("."), k))
    table = pa.Table.from_pylist([{c: d.get(c) for c in columns} for d in flat])
    p = Path(path)
    pq.write_table(table, p)
    return p

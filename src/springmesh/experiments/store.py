"""Durable results: one SQLite row per finished case, written the moment the case finishes.

Rows are keyed by `Case.key` (a hash of the fully resolved scene and the solver), so rerunning a sweep
skips every case already in the database, whatever killed the previous run. Only the process that
owns the `ResultStore` writes to it (with Dask, results travel back to the client first). Rows travel
between databases (another machine, a later sitting on a fresh checkout) as JSON Lines: `export_rows`
and `import_rows`.
"""

from __future__ import annotations

import json
import sqlite3
import time
from pathlib import Path
from typing import Any, Iterator

SCHEMA = """
CREATE TABLE IF NOT EXISTS cases (
    key TEXT PRIMARY KEY,
    status TEXT NOT NULL,          -- "ok" (finished; see `settled`) or "failed"
    error TEXT,
    label TEXT,
    params TEXT NOT NULL,          -- JSON: swept values by dotted scene key
    tags TEXT NOT NULL,            -- JSON: report labels (joint, grid, variant...)
    metrics TEXT NOT NULL,         -- JSON: D_mean, K_eq, settle time, wall time...
    info TEXT NOT NULL,            -- JSON: solver, dt, versions, machine, git commit
    scene TEXT NOT NULL,           -- JSON: the fully resolved scene
    finished_at REAL NOT NULL      -- Unix time
);
"""


class ResultStore:
    """store = ResultStore(DIR / "results.sqlite"); store.put(row); store.rows()."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(self.path)
        self._db.execute("PRAGMA journal_mode=WAL")  # a kill mid-write leaves earlier rows intact
        self._db.executescript(SCHEMA)
        self._db.commit()

    def close(self) -> None:
        self._db.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def done_keys(self, *, include_failed: bool = True) -> set[str]:
        q = "SELECT key FROM cases" + ("" if include_failed else " WHERE status = 'ok'")
        return {k for (k,) in self._db.execute(q)}

    def put(self, row: dict[str, Any]) -> None:
        """Insert or replace one finished case and commit at once."""
        self._db.execute(
            "INSERT OR REPLACE INTO cases VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (
                row["key"], row["status"], row.get("error"), row.get("label"),
                json.dumps(row.get("params", {})), json.dumps(row.get("tags", {})),
                json.dumps(row.get("metrics", {})), json.dumps(row.get("info", {})),
                json.dumps(row.get("scene", {})), row.get("finished_at", time.time()),
            ),
        )
        self._db.commit()

    def rows(self, keys: set[str] | None = None) -> list[dict[str, Any]]:
        """Every stored case (or those in `keys`), oldest first, JSON fields decoded."""
        return [r for r in self._iter() if keys is None or r["key"] in keys]

    def _iter(self) -> Iterator[dict[str, Any]]:
        cur = self._db.execute(
            "SELECT key, status, error, label, params, tags, metrics, info, scene, finished_at "
            "FROM cases ORDER BY finished_at"
        )
        for key, status, error, label, params, tags, metrics, info, scene, finished in cur:
            yield {
                "key": key, "status": status, "error": error, "label": label,
                "params": json.loads(params), "tags": json.loads(tags), "metrics": json.loads(metrics),
                "info": json.loads(info), "scene": json.loads(scene), "finished_at": finished,
            }

    def export_rows(self, path: str | Path, keys: set[str] | None = None) -> int:
        """Write every stored case (or those in `keys`) to `path` as JSON Lines, one row a line, oldest first;
        -> how many. The file is written whole, then moved into place: an interrupted export leaves the old one."""
        path = Path(path)
        rows = self.rows(keys)
        tmp = path.with_name(path.name + ".tmp")
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "w") as fh:
            for r in rows:
                fh.write(json.dumps(r, sort_keys=True) + "\n")
        tmp.replace(path)
        return len(rows)

    def import_rows(self, path: str | Path, keys: set[str] | None = None) -> tuple[int, int, int]:
        """Store the rows of a JSON Lines file written by `export_rows` -> (imported, already here, not wanted).
        A case already in this database keeps its row; with `keys`, rows of other cases are left out."""
        done = self.done_keys()
        counts = [0, 0, 0]
        with open(path) as fh:
            for number, line in enumerate(fh, 1):
                if not line.strip():
                    continue
                try:
                    row = json.loads(line)
                    key = row["key"]
                except (json.JSONDecodeError, KeyError, TypeError) as err:
                    raise ValueError(f"{path}, line {number}: not a stored row ({err}); write the file with "
                                     "--export-rows") from None
                if keys is not None and key not in keys:
                    counts[2] += 1
                elif key in done:
                    counts[1] += 1
                else:
                    self.put(row)
                    done.add(key)
                    counts[0] += 1
        return counts[0], counts[1], counts[2]

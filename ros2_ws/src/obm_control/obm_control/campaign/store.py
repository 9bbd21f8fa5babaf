"""Results store: one Parquet table, one row per run, written crash-safe.

Layout of an output directory::

    OUT/results.parquet          consolidated table (sorted by cell)
    OUT/parts/part-*.parquet     rows of finished chunks not yet consolidated
    OUT/campaign.json            the campaign's name, source file and summary

Every finished chunk is written to ``parts/.name.tmp`` and renamed into place (atomic on POSIX), so a
kill at any moment leaves whole part files only: no finished row is lost, none is half-written.
Reading takes ``results.parquet`` and all parts and keeps one row per ``cell_id`` (the first finished
one; a cell whose run stopped with an error is run again by ``--resume``), so a crash between
consolidating and deleting the parts cannot duplicate rows.
"""
from __future__ import annotations

import json
import os
import uuid
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

RESULTS = "results.parquet"


def _norm(v):
    """Cell values as Parquet-friendly scalars: numbers → float, str, everything else → sorted JSON."""
    if isinstance(v, bool):
        return v
    if isinstance(v, (int, float)):
        return float(v)
    if isinstance(v, str):
        return v
    return json.dumps(v, sort_keys=True)


def axis_types(cells) -> dict:
    """Arrow type of every axis column over all cells (numbers → float64, anything else → string)."""
    from .cells import METRIC_NAMES
    kinds: dict = {}
    for c in cells:
        for k, v in c.values.items():
            kinds.setdefault(f"{k}_axis" if k in METRIC_NAMES else k, set()).add(type(_norm(v)))
    return {k: pa.float64() if s == {float} else pa.bool_() if s == {bool} else pa.string() for k, s in kinds.items()}


def rows_to_table(rows: list[dict], types: dict) -> pa.Table:
    cols = list(dict.fromkeys(k for r in rows for k in r))
    arrays = {}
    for k in cols:
        vals = [r.get(k) for r in rows]
        if k in types:
            t = types[k]
            vals = [None if v is None else (str(_norm(v)) if t == pa.string() and not isinstance(v, str)
                                            else _norm(v)) for v in vals]
            arrays[k] = pa.array(vals, type=t)
        else:
            arrays[k] = pa.array(vals)
    return pa.table(arrays)


class Store:
    """The results of one output directory."""

    def __init__(self, out):
        self.out = Path(out)
        self.parts = self.out / "parts"

    def write_part(self, rows: list[dict], types: dict) -> Path:
        """Write finished rows as one part file (temp file + atomic rename)."""
        self.parts.mkdir(parents=True, exist_ok=True)
        name = f"part-{min(r['cell'] for r in rows):07d}-{uuid.uuid4().hex[:8]}.parquet"
        tmp = self.parts / f".{name}.tmp"
        pq.write_table(rows_to_table(rows, types), tmp)
        os.replace(tmp, self.parts / name)
        return self.parts / name

    def _files(self) -> list[Path]:
        files = [self.out / RESULTS] if (self.out / RESULTS).is_file() else []
        return files + (sorted(self.parts.glob("part-*.parquet")) if self.parts.is_dir() else [])

    def read(self) -> pa.Table | None:
        """All stored rows, one per cell_id, sorted by (cell, cell_id); None when empty."""
        files = self._files()
        if not files:
            return None
        table = pa.concat_tables([pq.read_table(f) for f in files], promote_options="permissive")
        ids = table.column("cell_id").to_pylist()
        errs = table.column("error").to_pylist() if "error" in table.column_names else [""] * len(ids)
        pick: dict = {}                  # cell_id -> row: the first finished one, else the first one
        for i, (c, e) in enumerate(zip(ids, errs)):
            if c not in pick or (errs[pick[c]] and not e):
                pick[c] = i
        table = table.take(pa.array(sorted(pick.values()), type=pa.int64()))
        return table.sort_by([("cell", "ascending"), ("cell_id", "ascending")])

    def done_ids(self) -> set:
        """cell_ids with a stored finished row (a row whose run stopped with an error is run again)."""
        ids = set()
        for f in self._files():
            t = pq.read_table(f, columns=["cell_id", "error"])
            ids.update(c for c, e in zip(t.column("cell_id").to_pylist(), t.column("error").to_pylist()) if not e)
        return ids

    def consolidate(self, index_of: dict | None = None) -> pa.Table | None:
        """Merge parts into results.parquet (atomic), renumbering ``cell`` by ``index_of`` (cell_id →
        index of the current campaign; rows of other cells keep theirs), then delete the parts."""
        table = self.read()
        if table is None:
            return None
        if index_of:
            ids = table.column("cell_id").to_pylist()
            old = table.column("cell").to_pylist()
            base = len(index_of)
            cell = [index_of.get(c, base + o) for c, o in zip(ids, old)]
            table = table.set_column(table.schema.get_field_index("cell"), "cell", pa.array(cell, type=pa.int64()))
            table = table.sort_by([("cell", "ascending"), ("cell_id", "ascending")])
        tmp = self.out / f".{RESULTS}.tmp"
        pq.write_table(table, tmp)
        os.replace(tmp, self.out / RESULTS)
        if self.parts.is_dir():
            for f in [*self.parts.glob("part-*.parquet"), *self.parts.glob(".part-*.tmp")]:   # tmp: killed mid-write
                f.unlink()
        return table


def read_table(path) -> pa.Table:
    """A results table from a directory (results + parts) or a Parquet file."""
    path = Path(path)
    if path.is_dir():
        t = Store(path).read()
        if t is None:
            raise FileNotFoundError(f"{path} holds no campaign results")
        return t
    return pq.read_table(path)

"""The catalog: one SQLite file, one row per evaluated design.

Why SQLite (the standard library's ``sqlite3``) rather than DuckDB or Parquet: several processes may write one
catalog at once (two sweeps sharing an output, a user's script adding rows), and SQLite serializes writers of one
file across processes with its file locks, while DuckDB lets only one process open a database for writing at a
time (a second one fails on the lock) and Parquet files cannot be appended to in place. The rows are small (a
6x6 tensor, a cell spec of a few kB) and the queries are range filters over at most some 1e5 rows, so a columnar
engine gains nothing; and sqlite3 needs no dependency. WAL mode lets readers go on while one writer writes, and
the busy timeout makes a writer wait for another's transaction instead of failing (WAL needs a local file
system: not NFS).

A record (:meth:`Catalog.records`) is a dict with the columns of :data:`NUMBERS` and :data:`TEXTS`, the JSON
columns of :data:`JSON_COLUMNS` decoded: ``elasticity_tensor`` (6x6, Pa), ``cell`` (the spec of
:mod:`.cells`), ``parameters`` (what produced it: the design's parameters or the random cell's settings),
``objective`` (the design objective's table, or None for a plain evaluation), ``material``.
"""

import json
import sqlite3
from pathlib import Path

import numpy as np

from starvoronoi.catalog.cells import build_cell
from starvoronoi.catalog.properties import AXIS_PAIRS

BUSY_TIMEOUT_MS = 120_000
"""How long a writer waits for another's transaction before failing."""

NUMBERS = ("relative_density", "E_min", "E_max", "E_hill", "anisotropy", *(f"nu_{p}" for p in AXIS_PAIRS),
           "E_solid", "nu_solid", "thickness", "triangles", "created")
"""Numeric columns (``anisotropy = E_min / E_max``; ``E_solid``, ``nu_solid``, ``thickness``: the shell
material; ``triangles``: of the shell evaluated; ``created``: Unix time); :meth:`Catalog.query` filters on
these."""

TEXTS = ("id", "kind", "name", "code_version")
JSON_COLUMNS = ("elasticity_tensor", "cell", "parameters", "objective", "material")

_SCHEMA = ("CREATE TABLE IF NOT EXISTS designs (id TEXT PRIMARY KEY, "
           + ", ".join(f"{c} TEXT" for c in TEXTS[1:] + JSON_COLUMNS) + ", "
           + ", ".join(f"{c} REAL" for c in NUMBERS) + ")")


class Catalog:
    """A catalog file (created if missing; api.md "Catalog").

    Parameters
    ----------
    path : str or Path
        The SQLite file.
    """

    def __init__(self, path):
        self.path = Path(path)
        with self._connect() as db:
            db.execute(_SCHEMA)

    def _connect(self):
        db = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT_MS / 1000)
        db.execute(f"PRAGMA busy_timeout = {BUSY_TIMEOUT_MS}")
        db.execute("PRAGMA journal_mode = WAL")
        return db

    def __len__(self):
        with self._connect() as db:
            return db.execute("SELECT COUNT(*) FROM designs").fetchone()[0]

    def __repr__(self):
        return f"Catalog({str(self.path)!r}, {len(self)} designs)"

    def add(self, record):
        """Insert or replace (same ``id``: a task run again) one record, in one transaction."""
        missing = [c for c in TEXTS + JSON_COLUMNS + NUMBERS if c not in record and c != "anisotropy"]
        if missing:
            raise ValueError(f"a catalog record needs {missing[0]!r}")
        row = {**record, "anisotropy": record["E_min"] / record["E_max"]}
        columns = TEXTS + JSON_COLUMNS + NUMBERS
        values = [json.dumps(row[c], allow_nan=False) if c in JSON_COLUMNS else row[c] for c in columns]
        with self._connect() as db:
            db.execute(f"INSERT OR REPLACE INTO designs ({', '.join(columns)}) VALUES "
                       f"({', '.join('?' * len(columns))})", values)

    def records(self, where="", values=()):
        """Every record (module notes), oldest first; ``where``/``values``: an SQL condition (internal use)."""
        columns = TEXTS + JSON_COLUMNS + NUMBERS
        with self._connect() as db:
            rows = db.execute(f"SELECT {', '.join(columns)} FROM designs {where} ORDER BY created, id",
                              values).fetchall()
        return [_record(dict(zip(columns, row))) for row in rows]

    def ids(self):
        """The ids of every record."""
        with self._connect() as db:
            return {row[0] for row in db.execute("SELECT id FROM designs")}

    def query(self, **ranges):
        """Records with every named property in its range: ``query(relative_density=(0.05, 0.1),
        nu_xy=(None, 0))`` (bounds inclusive; None: unbounded); keys from :data:`NUMBERS`, plus ``kind``."""
        conditions, values = [], []
        for key, bounds in ranges.items():
            if key == "kind":
                conditions.append("kind = ?")
                values.append(bounds)
                continue
            if key not in NUMBERS:
                raise ValueError(f"query: unknown property {key!r}; one of {', '.join(NUMBERS)} or kind")
            if not (isinstance(bounds, (tuple, list)) and len(bounds) == 2):
                raise ValueError(f"query: {key} must be a (low, high) pair, got {bounds!r}")
            for op, bound in zip((">=", "<="), bounds):
                if bound is not None:
                    conditions.append(f"{key} {op} ?")
                    values.append(float(bound))
        return self.records("WHERE " + " AND ".join(conditions) if conditions else "", values)

    def nearest(self, target, among=None):
        """The record closest to ``target`` (``{property: value}``, keys from :data:`NUMBERS`): the least sum of
        squared differences, each divided by that property's range over the catalog (so units do not matter).
        ``among``: choose from these records instead (records of this catalog, possibly with derived properties
        added, which ``target`` may then name).

        Raises
        ------
        ValueError
            An unknown property, or an empty catalog.
        """
        records = self.records() if among is None else list(among)
        known = NUMBERS if among is None else [k for k in target if records and all(k in r for r in records)]
        unknown = [k for k in target if k not in known]
        if unknown or not target:
            raise ValueError(f"nearest: target needs properties from {', '.join(NUMBERS)}, got {sorted(target)}")
        if not records:
            raise ValueError(f"nearest: the catalog {self.path} is empty" if among is None
                             else "nearest: no records to choose from")
        table = np.array([[r[k] for k in target] for r in records], dtype=float)
        spread = np.ptp(table, axis=0)
        spread[spread == 0] = 1.0
        distance = np.sum(((table - np.array(list(target.values()), dtype=float)) / spread) ** 2, axis=1)
        return records[int(np.argmin(distance))]

    @staticmethod
    def build(record):
        """The :class:`UnitCell` of a record (exactly the one evaluated; mesh it with ``record["cell"]["mesh"]``)."""
        return build_cell(record["cell"])


def _record(row):
    for c in JSON_COLUMNS:
        row[c] = json.loads(row[c])
    row["elasticity_tensor"] = np.array(row["elasticity_tensor"])
    return row

"""SQLite persistence for the web app: missions, plans and planning jobs.

Everything the API returns lives here, so a restart loses nothing that finished. Missions
and plans are stored in their JSON file formats (``sprayplan.mission/1``,
``sprayplan.plan/2``), so what the database holds can be read back by the library's own
parsers. One connection, guarded by a lock, serves every thread.
"""

from __future__ import annotations

import json
import math
import os
import sqlite3
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

SCHEMA_VERSION = 1

SCHEMA = """
CREATE TABLE IF NOT EXISTS missions (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    created REAL NOT NULL,
    name TEXT NOT NULL,
    source TEXT NOT NULL,
    n INTEGER NOT NULL,
    drones INTEGER NOT NULL,
    body TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS jobs (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    created REAL NOT NULL,
    kind TEXT NOT NULL,
    mission_id INTEGER NOT NULL REFERENCES missions(id) ON DELETE CASCADE,
    parent_plan_id INTEGER,
    request TEXT NOT NULL,
    status TEXT NOT NULL,
    started REAL,
    finished REAL,
    progress TEXT,
    error TEXT,
    plan_id INTEGER
);
CREATE TABLE IF NOT EXISTS plans (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    created REAL NOT NULL,
    mission_id INTEGER NOT NULL REFERENCES missions(id) ON DELETE CASCADE,
    job_id INTEGER,
    method TEXT NOT NULL,
    makespan REAL NOT NULL,
    body TEXT NOT NULL,
    solver TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS jobs_status ON jobs(status);
CREATE INDEX IF NOT EXISTS plans_mission ON plans(mission_id);
CREATE TABLE IF NOT EXISTS backgrounds (
    mission_id INTEGER PRIMARY KEY REFERENCES missions(id) ON DELETE CASCADE,
    created REAL NOT NULL,
    source TEXT NOT NULL,
    bounds TEXT NOT NULL,
    png BLOB NOT NULL
);
"""

# columns added after the first release: (table, column, declaration); added in place to
# an existing database (an older server still reads it: it never names them)
ADDED_COLUMNS = (("plans", "name", "TEXT"),)

QUEUED, RUNNING, DONE, FAILED, CANCELLED = "queued", "running", "done", "failed", "cancelled"
ACTIVE = (QUEUED, RUNNING)
TERMINAL = (DONE, FAILED, CANCELLED)


@dataclass(frozen=True)
class MissionRow:
    id: int
    created: float
    name: str
    source: str
    n: int
    drones: int
    body: dict[str, Any]


@dataclass(frozen=True)
class JobRow:
    id: int
    created: float
    kind: str
    mission_id: int
    parent_plan_id: int | None
    request: dict[str, Any]
    status: str
    started: float | None
    finished: float | None
    progress: dict[str, Any] | None
    error: str | None
    plan_id: int | None


@dataclass(frozen=True)
class PlanRow:
    id: int
    created: float
    mission_id: int
    job_id: int | None
    method: str
    makespan: float
    body: dict[str, Any]
    solver: dict[str, Any]
    name: str | None = None


@dataclass(frozen=True)
class BackgroundRow:
    mission_id: int
    created: float
    source: str
    bounds: list[float]  # xmin, ymin, xmax, ymax in the mission frame, metres
    png: bytes


def _dump(value: Any) -> str:
    return json.dumps(value, separators=(",", ":"), allow_nan=False)


def finite_json(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (JSON has no inf or nan)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(v) for v in value]
    return value


class Store:
    """The database behind one app. ``path`` may be ``":memory:"`` (nothing persists)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = str(path)
        if self.path != ":memory:":
            Path(self.path).parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.RLock()
        self._db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)
        self._db.row_factory = sqlite3.Row
        with self._lock:
            self._db.execute("PRAGMA foreign_keys = ON")
            if self.path != ":memory:":
                self._db.execute("PRAGMA journal_mode = WAL")
            version = self._db.execute("PRAGMA user_version").fetchone()[0]
            if version not in (0, SCHEMA_VERSION):
                raise RuntimeError(
                    f"{self.path}: database schema version {version} is not supported "
                    f"(expected {SCHEMA_VERSION})"
                )
            self._db.executescript(SCHEMA)
            self._add_columns()
            self._db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")

    def _add_columns(self) -> None:
        for table, column, decl in ADDED_COLUMNS:
            have = {r[1] for r in self._db.execute(f"PRAGMA table_info({table})").fetchall()}
            if column not in have:
                self._db.execute(f"ALTER TABLE {table} ADD COLUMN {column} {decl}")

    def close(self) -> None:
        with self._lock:
            self._db.close()

    @contextmanager
    def _tx(self) -> Iterator[sqlite3.Connection]:
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                yield self._db
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
            self._db.execute("COMMIT")

    def _one(self, sql: str, args: tuple[Any, ...]) -> sqlite3.Row | None:
        with self._lock:
            row: sqlite3.Row | None = self._db.execute(sql, args).fetchone()
            return row

    def _all(self, sql: str, args: tuple[Any, ...] = ()) -> list[sqlite3.Row]:
        with self._lock:
            return list(self._db.execute(sql, args).fetchall())

    # missions -----------------------------------------------------------------
    def add_mission(self, body: dict[str, Any], source: str) -> MissionRow:
        now = time.time()
        with self._tx() as db:
            cur = db.execute(
                "INSERT INTO missions (created, name, source, n, drones, body) VALUES (?,?,?,?,?,?)",
                (now, str(body.get("name") or ""), source, len(body["targets"]), int(body["drones"]),
                 _dump(body)),
            )
            mid = int(cur.lastrowid or 0)
        row = self.mission(mid)
        assert row is not None
        return row

    def mission(self, mission_id: int) -> MissionRow | None:
        r = self._one("SELECT * FROM missions WHERE id = ?", (mission_id,))
        return None if r is None else _mission_row(r)

    def missions(self, limit: int = 100) -> list[MissionRow]:
        return [_mission_row(r) for r in
                self._all("SELECT * FROM missions ORDER BY id DESC LIMIT ?", (limit,))]

    def rename_mission(self, mission_id: int, name: str) -> bool:
        """Set the mission's name (the column and the name inside its JSON)."""
        with self._tx() as db:
            r = db.execute("SELECT body FROM missions WHERE id = ?", (mission_id,)).fetchone()
            if r is None:
                return False
            body = json.loads(r[0]) | {"name": name}
            db.execute("UPDATE missions SET name = ?, body = ? WHERE id = ?",
                       (name, _dump(body), mission_id))
            return True

    def delete_mission(self, mission_id: int) -> bool:
        with self._tx() as db:
            cur = db.execute("DELETE FROM missions WHERE id = ?", (mission_id,))
            return cur.rowcount > 0

    # jobs ---------------------------------------------------------------------
    def add_job(self, kind: str, mission_id: int, request: dict[str, Any],
                parent_plan_id: int | None = None) -> JobRow:
        with self._tx() as db:
            cur = db.execute(
                "INSERT INTO jobs (created, kind, mission_id, parent_plan_id, request, status) "
                "VALUES (?,?,?,?,?,?)",
                (time.time(), kind, mission_id, parent_plan_id, _dump(request), QUEUED),
            )
            jid = int(cur.lastrowid or 0)
        row = self.job(jid)
        assert row is not None
        return row

    def job(self, job_id: int) -> JobRow | None:
        r = self._one("SELECT * FROM jobs WHERE id = ?", (job_id,))
        return None if r is None else _job_row(r)

    def jobs(self, limit: int = 100, status: str | None = None) -> list[JobRow]:
        if status is None:
            rows = self._all("SELECT * FROM jobs ORDER BY id DESC LIMIT ?", (limit,))
        else:
            rows = self._all("SELECT * FROM jobs WHERE status = ? ORDER BY id DESC LIMIT ?",
                             (status, limit))
        return [_job_row(r) for r in rows]

    def mission_jobs(self, mission_id: int) -> list[JobRow]:
        """Every job of a mission, newest first."""
        rows = self._all("SELECT * FROM jobs WHERE mission_id = ? ORDER BY id DESC", (mission_id,))
        return [_job_row(r) for r in rows]

    def count_active_jobs(self) -> int:
        r = self._one("SELECT COUNT(*) FROM jobs WHERE status IN (?, ?)", ACTIVE)
        return int(r[0]) if r else 0

    def job_started(self, job_id: int) -> None:
        with self._tx() as db:
            db.execute("UPDATE jobs SET status = ?, started = ? WHERE id = ? AND status = ?",
                       (RUNNING, time.time(), job_id, QUEUED))

    def job_progress(self, job_id: int, progress: dict[str, Any]) -> None:
        with self._tx() as db:
            db.execute("UPDATE jobs SET progress = ? WHERE id = ?",
                       (_dump(finite_json(progress)), job_id))

    def job_finished(self, job_id: int, status: str, *, error: str | None = None,
                     plan_id: int | None = None) -> None:
        """Move an active job to a terminal status (a job already finished is left alone)."""
        assert status in TERMINAL
        with self._tx() as db:
            db.execute(
                "UPDATE jobs SET status = ?, finished = ?, error = ?, plan_id = ? "
                "WHERE id = ? AND status IN (?, ?)",
                (status, time.time(), error, plan_id, job_id, *ACTIVE),
            )

    def fail_interrupted_jobs(self, reason: str) -> list[int]:
        """Mark every queued or running job failed (used when the server starts or stops)."""
        with self._tx() as db:
            ids = [int(r[0]) for r in
                   db.execute("SELECT id FROM jobs WHERE status IN (?, ?)", ACTIVE).fetchall()]
            db.execute("UPDATE jobs SET status = ?, finished = ?, error = ? WHERE status IN (?, ?)",
                       (FAILED, time.time(), reason, *ACTIVE))
        return ids

    # plans --------------------------------------------------------------------
    def add_plan_for_job(self, job_id: int, body: dict[str, Any], solver: dict[str, Any]) -> PlanRow:
        """Store a finished job's plan and mark the job done, in one transaction."""
        job = self.job(job_id)
        assert job is not None
        with self._tx() as db:
            cur = db.execute(
                "INSERT INTO plans (created, mission_id, job_id, method, makespan, body, solver) "
                "VALUES (?,?,?,?,?,?,?)",
                (time.time(), job.mission_id, job_id, str(solver.get("method", "")),
                 float(body["metrics"]["makespan"]), _dump(body), _dump(solver)),
            )
            pid = int(cur.lastrowid or 0)
            db.execute(
                "UPDATE jobs SET status = ?, finished = ?, plan_id = ?, error = NULL "
                "WHERE id = ? AND status IN (?, ?)",
                (DONE, time.time(), pid, job_id, *ACTIVE),
            )
        row = self.plan(pid)
        assert row is not None
        return row

    def plan(self, plan_id: int) -> PlanRow | None:
        r = self._one("SELECT * FROM plans WHERE id = ?", (plan_id,))
        return None if r is None else _plan_row(r)

    def plans(self, mission_id: int | None = None, limit: int = 100) -> list[PlanRow]:
        if mission_id is None:
            rows = self._all("SELECT * FROM plans ORDER BY id DESC LIMIT ?", (limit,))
        else:
            rows = self._all("SELECT * FROM plans WHERE mission_id = ? ORDER BY id DESC LIMIT ?",
                             (mission_id, limit))
        return [_plan_row(r) for r in rows]


    def rename_plan(self, plan_id: int, name: str | None) -> bool:
        with self._tx() as db:
            return db.execute("UPDATE plans SET name = ? WHERE id = ?", (name, plan_id)).rowcount > 0

    def delete_plan(self, plan_id: int) -> bool:
        """Delete a plan; the job that made it stays, with no plan."""
        with self._tx() as db:
            db.execute("UPDATE jobs SET plan_id = NULL WHERE plan_id = ?", (plan_id,))
            return db.execute("DELETE FROM plans WHERE id = ?", (plan_id,)).rowcount > 0

    # backgrounds ----------------------------------------------------------------
    def set_background(self, mission_id: int, png: bytes, bounds: list[float], source: str) -> None:
        """The mission's map background: a PNG and its [xmin, ymin, xmax, ymax] in metres."""
        with self._tx() as db:
            db.execute("INSERT OR REPLACE INTO backgrounds (mission_id, created, source, bounds, png) "
                       "VALUES (?,?,?,?,?)", (mission_id, time.time(), source, _dump(bounds), png))

    def background(self, mission_id: int) -> BackgroundRow | None:
        r = self._one("SELECT * FROM backgrounds WHERE mission_id = ?", (mission_id,))
        if r is None:
            return None
        return BackgroundRow(mission_id=r["mission_id"], created=r["created"], source=r["source"],
                             bounds=json.loads(r["bounds"]), png=bytes(r["png"]))

    def delete_background(self, mission_id: int) -> bool:
        with self._tx() as db:
            return db.execute("DELETE FROM backgrounds WHERE mission_id = ?",
                              (mission_id,)).rowcount > 0


def _mission_row(r: sqlite3.Row) -> MissionRow:
    return MissionRow(id=r["id"], created=r["created"], name=r["name"], source=r["source"],
                      n=r["n"], drones=r["drones"], body=json.loads(r["body"]))


def _job_row(r: sqlite3.Row) -> JobRow:
    return JobRow(
        id=r["id"], created=r["created"], kind=r["kind"], mission_id=r["mission_id"],
        parent_plan_id=r["parent_plan_id"], request=json.loads(r["request"]), status=r["status"],
        started=r["started"], finished=r["finished"],
        progress=json.loads(r["progress"]) if r["progress"] else None,
        error=r["error"], plan_id=r["plan_id"],
    )


def _plan_row(r: sqlite3.Row) -> PlanRow:
    return PlanRow(id=r["id"], created=r["created"], mission_id=r["mission_id"], job_id=r["job_id"],
                   method=r["method"], makespan=r["makespan"], body=json.loads(r["body"]),
                   solver=json.loads(r["solver"]), name=r["name"])

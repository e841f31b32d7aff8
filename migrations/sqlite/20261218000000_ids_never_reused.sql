-- no-transaction
-- Ids are never given twice. An INTEGER PRIMARY KEY takes max(id) + 1, so deleting the newest
-- log, model or job gave its id (and its URL, /api/models/ID, /models/ID) to the next one;
-- AUTOINCREMENT remembers the highest id ever used (sqlite_sequence) instead. SQLite cannot
-- add AUTOINCREMENT to a table, so each table is rebuilt the documented way (foreign keys off,
-- new table, copy, drop, rename), in one transaction: the migration runs outside sqlx's
-- own (the first line) because foreign_keys cannot change inside one. Ids freed before this
-- migration above the highest one left are not known any more; from it on, none is reused.
PRAGMA foreign_keys = OFF;
BEGIN IMMEDIATE;

CREATE TABLE logs_new (
    id          INTEGER PRIMARY KEY AUTOINCREMENT,
    name        TEXT    NOT NULL,
    sha256      TEXT    NOT NULL UNIQUE,
    format      TEXT    NOT NULL CHECK (format IN ('csv', 'mat')),
    size        INTEGER NOT NULL,
    bytes       BLOB    NOT NULL,
    time_column TEXT    NOT NULL,
    columns     TEXT    NOT NULL,
    samples     INTEGER NOT NULL,
    sample_time REAL    NOT NULL,
    duration    REAL    NOT NULL,
    drone       TEXT,
    kp          REAL,
    notes       TEXT,
    mapping     TEXT,
    reference   TEXT,
    created_at  TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);
INSERT INTO logs_new (id, name, sha256, format, size, bytes, time_column, columns, samples,
                      sample_time, duration, drone, kp, notes, mapping, reference, created_at)
    SELECT id, name, sha256, format, size, bytes, time_column, columns, samples,
           sample_time, duration, drone, kp, notes, mapping, reference, created_at FROM logs;
DROP TABLE logs;
ALTER TABLE logs_new RENAME TO logs;
CREATE INDEX logs_drone ON logs (drone);

CREATE TABLE models_new (
    id             INTEGER PRIMARY KEY AUTOINCREMENT,
    kind           TEXT    NOT NULL,
    name           TEXT    NOT NULL,
    notes          TEXT,
    method         TEXT    NOT NULL,
    drone          TEXT,
    tf             TEXT    NOT NULL,
    fit_percent    REAL,
    status         TEXT,
    result         TEXT    NOT NULL,
    settings       TEXT    NOT NULL,
    window         TEXT,
    quadid_version TEXT    NOT NULL,
    created_at     TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    result_version INTEGER NOT NULL DEFAULT 1
);
INSERT INTO models_new (id, kind, name, notes, method, drone, tf, fit_percent, status, result,
                        settings, window, quadid_version, created_at, result_version)
    SELECT id, kind, name, notes, method, drone, tf, fit_percent, status, result,
           settings, window, quadid_version, created_at, result_version FROM models;
DROP TABLE models;
ALTER TABLE models_new RENAME TO models;
CREATE INDEX models_kind ON models (kind);
CREATE INDEX models_drone ON models (drone);

CREATE TABLE jobs_new (
    id          INTEGER PRIMARY KEY AUTOINCREMENT,
    kind        TEXT    NOT NULL,
    request     TEXT    NOT NULL,
    status      TEXT    NOT NULL DEFAULT 'queued'
        CHECK (status IN ('queued', 'running', 'done', 'failed')),
    attempts    INTEGER NOT NULL DEFAULT 0,
    lease_owner TEXT,
    lease_until INTEGER,
    model_ids   TEXT,
    error       TEXT,
    created_at  TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    updated_at  TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);
INSERT INTO jobs_new (id, kind, request, status, attempts, lease_owner, lease_until, model_ids,
                      error, created_at, updated_at)
    SELECT id, kind, request, status, attempts, lease_owner, lease_until, model_ids,
           error, created_at, updated_at FROM jobs;
DROP TABLE jobs;
ALTER TABLE jobs_new RENAME TO jobs;
CREATE INDEX jobs_claim ON jobs (status, id);

COMMIT;
PRAGMA foreign_keys = ON;

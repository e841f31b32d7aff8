-- Fits run as durable jobs: the request as received, and where it stands. A worker claims a job
-- by taking a lease (lease_owner, lease_until in milliseconds since the Unix epoch on the
-- database's clock); a job whose lease ran out (its instance died) is claimed again, and
-- finishing checks the lease is still the worker's, so a job's models are stored once.
CREATE TABLE jobs (
    id          INTEGER PRIMARY KEY,
    kind        TEXT    NOT NULL,  -- the fit: height, pitch-sine, pitch-table, pitch-time, tf
    request     TEXT    NOT NULL,  -- JSON: the fit's body, without "async"
    status      TEXT    NOT NULL DEFAULT 'queued'
        CHECK (status IN ('queued', 'running', 'done', 'failed')),
    attempts    INTEGER NOT NULL DEFAULT 0,
    lease_owner TEXT,
    lease_until INTEGER,
    model_ids   TEXT,              -- JSON array of the stored models, when done
    error       TEXT,              -- JSON {code, message}, when failed
    created_at  TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
    updated_at  TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);

CREATE INDEX jobs_claim ON jobs (status, id);

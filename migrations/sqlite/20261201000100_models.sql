-- Identified and theoretical models with their provenance. A model outlives the logs it was
-- fitted on: deleting a log clears model_logs.log_id but keeps the sha256 and name, so the
-- model still says exactly which data produced it.
CREATE TABLE models (
    id             INTEGER PRIMARY KEY,
    kind           TEXT    NOT NULL,  -- height, pitch-sine, ..., theory-height, theory-pitch
    name           TEXT    NOT NULL,
    notes          TEXT,
    method         TEXT    NOT NULL,
    drone          TEXT,
    tf             TEXT    NOT NULL,  -- JSON {num, den, delay}
    fit_percent    REAL,
    status         TEXT,
    result         TEXT    NOT NULL,  -- JSON: the full fit report or the theory parameters
    settings       TEXT    NOT NULL,  -- JSON: the options the model was built with
    window         TEXT,              -- JSON [t0, t1] when the data was windowed
    quadid_version TEXT    NOT NULL,
    created_at     TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);

CREATE INDEX models_kind ON models (kind);
CREATE INDEX models_drone ON models (drone);

CREATE TABLE model_logs (
    model_id   INTEGER NOT NULL REFERENCES models (id) ON DELETE CASCADE,
    position   INTEGER NOT NULL,
    log_id     INTEGER REFERENCES logs (id) ON DELETE SET NULL,
    log_name   TEXT    NOT NULL,
    log_sha256 TEXT    NOT NULL,
    PRIMARY KEY (model_id, position)
);

CREATE INDEX model_logs_log ON model_logs (log_id);

-- Flight logs exactly as uploaded: the raw bytes are the record, the other columns are what
-- parsing them found (kept so listing logs never re-parses) and what the uploader said about
-- the flight. The sha256 is unique so the same file uploaded twice is one log.
CREATE TABLE logs (
    id          INTEGER PRIMARY KEY,
    name        TEXT    NOT NULL,
    sha256      TEXT    NOT NULL UNIQUE,
    format      TEXT    NOT NULL CHECK (format IN ('csv', 'mat')),
    size        INTEGER NOT NULL,
    bytes       BLOB    NOT NULL,
    time_column TEXT    NOT NULL,
    columns     TEXT    NOT NULL,  -- JSON array of the signal column names (time_column apart)
    samples     INTEGER NOT NULL,
    sample_time REAL    NOT NULL,
    duration    REAL    NOT NULL,
    drone       TEXT,
    kp          REAL,
    notes       TEXT,
    mapping     TEXT,              -- JSON object: role (input, output, ...) -> column name
    reference   TEXT,              -- reference schedule, "value@time,..."
    created_at  TEXT    NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now'))
);

CREATE INDEX logs_drone ON logs (drone);

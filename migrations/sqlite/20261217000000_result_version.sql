-- The version of the result JSON a row holds (see identify::fit::FIT_SCHEMA_VERSION); rows
-- written before it was recorded are version 1.
ALTER TABLE models ADD COLUMN result_version INTEGER NOT NULL DEFAULT 1;

-- Counts every change to what a stored model's representation shows (its row, its sources,
-- its tags, and the logs its sources name), so that a server keeping representations in
-- memory can tell such a change from the inserts that fits and uploads make: the server's
-- watcher reads this count when SQLite's data_version says another connection committed, and
-- lets its representations go only when the count moved. Triggers, so that every writer
-- counts, a script's SQL as much as the server's. A new model's rows are inserts and do not
-- count: nothing can have kept a model that did not exist.
CREATE TABLE model_changes (
    id    INTEGER PRIMARY KEY CHECK (id = 1),
    count INTEGER NOT NULL
);
INSERT INTO model_changes (id, count) VALUES (1, 0);

CREATE TRIGGER models_updated AFTER UPDATE ON models
BEGIN UPDATE model_changes SET count = count + 1 WHERE id = 1; END;
CREATE TRIGGER models_deleted AFTER DELETE ON models
BEGIN UPDATE model_changes SET count = count + 1 WHERE id = 1; END;
CREATE TRIGGER model_logs_updated AFTER UPDATE ON model_logs
BEGIN UPDATE model_changes SET count = count + 1 WHERE id = 1; END;
CREATE TRIGGER model_logs_deleted AFTER DELETE ON model_logs
BEGIN UPDATE model_changes SET count = count + 1 WHERE id = 1; END;
CREATE TRIGGER model_tags_inserted AFTER INSERT ON model_tags
BEGIN UPDATE model_changes SET count = count + 1 WHERE id = 1; END;
CREATE TRIGGER model_tags_updated AFTER UPDATE ON model_tags
BEGIN UPDATE model_changes SET count = count + 1 WHERE id = 1; END;
CREATE TRIGGER model_tags_deleted AFTER DELETE ON model_tags
BEGIN UPDATE model_changes SET count = count + 1 WHERE id = 1; END;
-- A log's deletion sets its models' model_logs.log_id to NULL by a foreign-key action.
CREATE TRIGGER logs_deleted AFTER DELETE ON logs
BEGIN UPDATE model_changes SET count = count + 1 WHERE id = 1; END;

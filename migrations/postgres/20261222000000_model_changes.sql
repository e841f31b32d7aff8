-- Every change to what a stored model's representation shows (its row, its sources, its tags,
-- and the logs its sources name) is announced on the channel quadid_model_changes, at commit,
-- so that every instance keeping representations in memory lets them go. Triggers, so that
-- every writer announces, a script's SQL as much as the server's. A new model's rows are
-- inserts and are not announced: nothing can have kept a model that did not exist. (SQLite,
-- which has no notifications, counts the same changes in a table: migrations/sqlite.)
CREATE FUNCTION quadid_model_changed() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    PERFORM pg_notify('quadid_model_changes', '');
    RETURN NULL;
END
$$;

CREATE TRIGGER models_changed AFTER UPDATE OR DELETE OR TRUNCATE ON models
    FOR EACH STATEMENT EXECUTE FUNCTION quadid_model_changed();
CREATE TRIGGER model_logs_changed AFTER UPDATE OR DELETE OR TRUNCATE ON model_logs
    FOR EACH STATEMENT EXECUTE FUNCTION quadid_model_changed();
CREATE TRIGGER model_tags_changed AFTER INSERT OR UPDATE OR DELETE OR TRUNCATE ON model_tags
    FOR EACH STATEMENT EXECUTE FUNCTION quadid_model_changed();
CREATE TRIGGER logs_deleted AFTER DELETE OR TRUNCATE ON logs
    FOR EACH STATEMENT EXECUTE FUNCTION quadid_model_changed();

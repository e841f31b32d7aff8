-- Tags a class sets on its models, as in migrations/sqlite.
CREATE TABLE model_tags (
    model_id BIGINT NOT NULL REFERENCES models (id) ON DELETE CASCADE,
    tag      TEXT   NOT NULL,
    PRIMARY KEY (model_id, tag)
);

CREATE INDEX model_tags_tag ON model_tags (tag);

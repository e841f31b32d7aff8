-- Tags a class sets on its models (PATCH /api/models/{id} with "tags"), to mark reference
-- models and find them again (GET /api/models?tag=...).
CREATE TABLE model_tags (
    model_id INTEGER NOT NULL REFERENCES models (id) ON DELETE CASCADE,
    tag      TEXT    NOT NULL,
    PRIMARY KEY (model_id, tag)
);

CREATE INDEX model_tags_tag ON model_tags (tag);

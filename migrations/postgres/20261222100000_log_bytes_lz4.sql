-- The stored bytes of each log, TOASTed with lz4 rather than the default pglz: on the load
-- script's 2 000-row CSV an upload runs about 2.5 times as many a second (pglz compressing
-- each log's bytes was most of its insert), for a quarter of the raw size stored instead of a
-- fifth. Values already stored keep their compression. A server built without lz4 (or older
-- than PostgreSQL 14) keeps pglz: the statement is run as a string so that its refusal can be
-- caught, and the migration goes on.
DO $$
BEGIN
    EXECUTE 'ALTER TABLE logs ALTER COLUMN bytes SET COMPRESSION lz4';
EXCEPTION WHEN OTHERS THEN
    RAISE NOTICE 'log bytes keep the default compression: %', SQLERRM;
END
$$;

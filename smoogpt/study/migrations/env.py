"""Alembic environment of the study database: run by `smoogpt.study.storage.migrate`, which
passes an open connection (inside its transaction) in `config.attributes["connection"]`.

Offline (SQL script) mode is not supported: migrations always run against a live database.
"""

from alembic import context

from smoogpt.study.storage import VERSION_TABLE, metadata

connection = context.config.attributes.get("connection")
if connection is None or context.is_offline_mode():
    raise RuntimeError("study migrations run through smoogpt.study.storage.migrate(engine), "
                       "which passes a live connection")
context.configure(connection=connection, target_metadata=metadata, version_table=VERSION_TABLE,
                  render_as_batch=connection.dialect.name == "sqlite")
with context.begin_transaction():
    context.run_migrations()

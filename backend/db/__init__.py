"""Persistence: the engine and tables (engine.py), the queries (repository.py), the
schema migrations (migrations/, Alembic)."""

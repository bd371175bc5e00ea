"""Path names are unique (the console and REST refuse a name already used, or replace
that path when asked). Existing duplicates keep their rows: every one but the oldest gets
its id appended, e.g. "seam (#7)".

Revision ID: 0003
Revises: 0002
"""

import sqlalchemy as sa
from alembic import op

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None


def upgrade() -> None:
    bind = op.get_bind()
    rows = bind.execute(sa.text("SELECT id, name FROM taught_paths ORDER BY id")).all()
    taken: set[str] = set()
    for path_id, name in rows:
        if name in taken:
            new = f"{name[:190]} (#{path_id})"
            bind.execute(sa.text("UPDATE taught_paths SET name = :n WHERE id = :i"),
                         {"n": new, "i": path_id})
            name = new
        taken.add(name)
    op.drop_index("ix_taught_paths_name", table_name="taught_paths")
    op.create_index("ix_taught_paths_name", "taught_paths", ["name"], unique=True)


def downgrade() -> None:
    op.drop_index("ix_taught_paths_name", table_name="taught_paths")
    op.create_index("ix_taught_paths_name", "taught_paths", ["name"], unique=False)

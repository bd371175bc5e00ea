"""Joint specifications, versioned (each edit a new row of the same name); a path's seam
name (paths sharing one are charted together) and the specification chosen for it.

Revision ID: 0004
Revises: 0003
"""

import sqlalchemy as sa
from alembic import op

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "joint_specs",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("name", sa.String(200), nullable=False),
        sa.Column("version", sa.Integer(), nullable=False),
        sa.Column("created", sa.DateTime(timezone=True), nullable=False),
        sa.Column("spec", sa.JSON(), nullable=False),
        sa.UniqueConstraint("name", "version", name="uq_joint_specs_name_version"),
    )
    op.create_index("ix_joint_specs_name", "joint_specs", ["name"])
    with op.batch_alter_table("taught_paths") as batch:
        batch.add_column(sa.Column("seam", sa.String(200), nullable=False, server_default=""))
        batch.add_column(sa.Column("spec_id", sa.Integer(), nullable=True))
    op.execute("UPDATE taught_paths SET seam = name")
    op.create_index("ix_taught_paths_seam", "taught_paths", ["seam"])


def downgrade() -> None:
    op.drop_index("ix_taught_paths_seam", table_name="taught_paths")
    with op.batch_alter_table("taught_paths") as batch:
        batch.drop_column("spec_id")
        batch.drop_column("seam")
    op.drop_index("ix_joint_specs_name", table_name="joint_specs")
    op.drop_table("joint_specs")

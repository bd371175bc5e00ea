"""Calibrations, versioned: every calibration stored (who, when, the document with its
residuals and uncertainty), the one in use marked by when it was activated; a path
records the version it was taught with.

Revision ID: 0005
Revises: 0004
"""

import sqlalchemy as sa
from alembic import op

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "calibrations",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("created", sa.DateTime(timezone=True), nullable=False),
        sa.Column("author", sa.String(200), nullable=False, server_default=""),
        sa.Column("note", sa.Text(), nullable=False, server_default=""),
        sa.Column("fingerprint", sa.String(80), nullable=False),
        sa.Column("document", sa.JSON(), nullable=False),
        sa.Column("activated", sa.DateTime(timezone=True), nullable=True),
    )
    op.create_index("ix_calibrations_fingerprint", "calibrations", ["fingerprint"])
    with op.batch_alter_table("taught_paths") as batch:
        batch.add_column(sa.Column("calibration_version", sa.Integer(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("taught_paths") as batch:
        batch.drop_column("calibration_version")
    op.drop_index("ix_calibrations_fingerprint", table_name="calibrations")
    op.drop_table("calibrations")

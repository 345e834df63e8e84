"""Textile jobs planned by a worker: the planning lease and its attempts on the job row.

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-16
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("textile_jobs",
                  sa.Column("plan_attempts", sa.Integer(), nullable=False, server_default="0"))
    op.add_column("textile_jobs", sa.Column("plan_owner", sa.String(200), nullable=True))
    op.add_column("textile_jobs", sa.Column("plan_expires_at", sa.DateTime(timezone=True), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("textile_jobs") as batch:
        batch.drop_column("plan_expires_at")
        batch.drop_column("plan_owner")
        batch.drop_column("plan_attempts")

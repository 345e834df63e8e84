"""Textile jobs: one row per job, one per work unit (the ledger), the bytes in the blob store.

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-16
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None

TS = sa.DateTime(timezone=True)
BIG = sa.BigInteger()


def upgrade() -> None:
    op.create_table(
        "textile_jobs",
        sa.Column("id", sa.String(32), nullable=False),
        sa.Column("owner_id", sa.String(32), nullable=False),
        sa.Column("state", sa.String(16), nullable=False),
        sa.Column("format", sa.String(16), nullable=False),
        sa.Column("options", sa.JSON(), nullable=False),
        sa.Column("upload_name", sa.String(255), nullable=False),
        sa.Column("upload_blob", sa.String(128), nullable=False),
        sa.Column("upload_size", BIG, nullable=False),
        sa.Column("upload_sha256", sa.String(64), nullable=False),
        sa.Column("plan_blob", sa.String(128), nullable=False),
        sa.Column("header_blob", sa.String(128), nullable=False),
        sa.Column("header_size", BIG, nullable=False),
        sa.Column("n_curves", sa.Integer(), nullable=False),
        sa.Column("n_fibers", BIG, nullable=False),
        sa.Column("n_vertices", BIG, nullable=False),
        sa.Column("n_units", sa.Integer(), nullable=False),
        sa.Column("units_done", sa.Integer(), nullable=False),
        sa.Column("vertices_done", BIG, nullable=False),
        sa.Column("bytes_done", BIG, nullable=False),
        sa.Column("total_bytes", BIG, nullable=True),
        sa.Column("etag", sa.String(64), nullable=True),
        sa.Column("reason", sa.Text(), nullable=True),
        sa.Column("created_at", TS, nullable=False),
        sa.Column("started_at", TS, nullable=True),
        sa.Column("finished_at", TS, nullable=True),
        sa.Column("updated_at", TS, nullable=False),
        sa.ForeignKeyConstraint(["owner_id"], ["api_keys.id"], ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("id"),
    )
    op.create_index("ix_textile_jobs_owner_id", "textile_jobs", ["owner_id"])
    op.create_index("ix_textile_jobs_state", "textile_jobs", ["state"])
    op.create_table(
        "textile_units",
        sa.Column("job_id", sa.String(32), nullable=False),
        sa.Column("index", sa.Integer(), nullable=False),
        sa.Column("run", sa.Integer(), nullable=False),
        sa.Column("spec", sa.JSON(), nullable=False),
        sa.Column("start", BIG, nullable=False),
        sa.Column("stop", BIG, nullable=False),
        sa.Column("state", sa.String(16), nullable=False),
        sa.Column("attempts", sa.Integer(), nullable=False),
        sa.Column("lease_owner", sa.String(200), nullable=True),
        sa.Column("lease_expires_at", TS, nullable=True),
        sa.Column("attempt_blob", sa.String(128), nullable=True),
        sa.Column("blob_key", sa.String(128), nullable=True),
        sa.Column("size", BIG, nullable=True),
        sa.Column("sha256", sa.String(64), nullable=True),
        sa.Column("seconds", sa.Float(), nullable=True),
        sa.Column("updated_at", TS, nullable=False),
        sa.ForeignKeyConstraint(["job_id"], ["textile_jobs.id"], ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("job_id", "index"),
    )
    op.create_index("ix_textile_units_state", "textile_units", ["state"])


def downgrade() -> None:
    op.drop_table("textile_units")
    op.drop_table("textile_jobs")

"""Textile jobs planned in the request (before 0005) that are still ``queued`` become ``running``.

Before revision 0005 ``POST /textiles`` planned a job and added its units at once,
leaving it ``queued`` until a worker claimed its first unit. Since then a
``queued`` job is one waiting for a planner, and only a ``running`` job's units
run; a planned job left ``queued`` by an upgrade is moved on here (started now).

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-16
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None

jobs = sa.table("textile_jobs", sa.column("state", sa.String), sa.column("n_units", sa.Integer),
                sa.column("started_at", sa.DateTime(timezone=True)))


def upgrade() -> None:
    now = sa.func.current_timestamp()
    op.execute(jobs.update().where(jobs.c.state == "queued", jobs.c.n_units > 0)
               .values(state="running", started_at=sa.func.coalesce(jobs.c.started_at, now)))


def downgrade() -> None:
    """Nothing to undo: a planned ``running`` job is what revision 0005's code expects too."""

"""A fit job carries its report's warnings at the top (``GET /fits/{id}``'s ``warnings``), so that a
client sees what the fit cannot vouch for without reading the report."""

from __future__ import annotations

from datetime import UTC, datetime

from api.routes.fits import job_out
from store.models import FitJob


def _job(report: dict | None, state: str) -> FitJob:
    now = datetime.now(UTC)
    return FitJob(id="job", owner_id="key", state=state, stage=None, progress=1.0, attempts=1, max_attempts=3,
                  input_hash="0" * 64, options={}, report=report, timings=None, reason=None, yarn_id=None,
                  created_at=now, started_at=now, finished_at=now, updated_at=now)


def test_a_fit_jobs_warnings_are_those_of_its_report():
    said = ["the sample spans 0.40 of a ply turn (the fitted ply pitch is 0.5 cm): K, the ply pitch and "
            "the ply radius rest on less than half a turn and may be wrong"]
    assert job_out(_job({"warnings": said, "samples": 1}, "succeeded")).warnings == said
    assert job_out(_job({"samples": 1}, "succeeded")).warnings == []
    assert job_out(_job(None, "queued")).warnings == []

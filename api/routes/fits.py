"""Fit jobs: upload measured fibers, follow the fit, read the report.

``POST /fits`` hands the uploads to :func:`store.fits.submit_fit`, which checks
them with the reader the worker uses, writes the job (state ``queued``) and
hands its id to the queue (:meth:`store.queue.JobQueue.fit`; when the broker is
unreachable the job stays queued in the ledger, where a worker's periodic sweep
finds it and enqueues it again). The job row is the ledger; the queue carries only ids.
"""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, File, Form, Query, Response, UploadFile

from api.deps import BlobsDep, CurrentKey, QueueDep, SessionDep, SettingsDep
from api.errors import ERROR_RESPONSES, ApiError
from api.schemas import JobOut, JobPage, Text, UploadOut
from core.model import MAX_PLIES
from store.fits import get_fit as get_key_fit
from store.fits import list_fits as list_key_fits
from store.fits import submit_fit
from store.models import FitJob, JobState
from store.uploads import UploadLimits

__all__ = ["router", "job_out"]

router = APIRouter(tags=["fits"], responses=ERROR_RESPONSES)

MAX_FILES = 64


def job_out(job: FitJob) -> JobOut:
    return JobOut(
        id=job.id, state=job.state, stage=job.stage, progress=job.progress, attempts=job.attempts,
        max_attempts=job.max_attempts, yarn_id=job.yarn_id, reason=job.reason, options=job.options,
        timings=job.timings, report=job.report, warnings=(job.report or {}).get("warnings", []),
        created_at=job.created_at, started_at=job.started_at,
        finished_at=job.finished_at, updated_at=job.updated_at,
        uploads=[UploadOut(role=u.role, position=u.position, name=u.original_name, size=u.size,
                           sha256=u.sha256) for u in job.uploads],
    )


@router.post("/fits", status_code=202, response_model=JobOut,
             summary="Upload measured fibers and queue a fit",
             responses={200: {"model": JobOut, "description": "the same upload was already queued"}})
def create_fit(
    session: SessionDep,
    settings: SettingsDep,
    blobs: BlobsDep,
    queue: QueueDep,
    key: CurrentKey,
    response: Response,
    fibers: Annotated[list[UploadFile], File(description="fiber-curve files (any format the core reads)")],
    ply_centers: Annotated[list[UploadFile] | None, File(description="optional ply-centre curves")] = None,
    plies: Annotated[int | None, Form(ge=2, le=MAX_PLIES, description="K, if known; the fitter "
                                                                      "fits 2 or more plies")] = None,
    name: Annotated[Text | None, Form(min_length=1, max_length=200)] = None,
    material: Annotated[Text | None, Form(max_length=100)] = None,
    notes: Annotated[Text, Form(max_length=10_000)] = "",
    c_min: Annotated[float, Form(gt=0, le=100, allow_inf_nan=False,
                                 description="classification constant c_min (Eq. 6)")] = 2.0,
    c_max: Annotated[float, Form(gt=0, le=100, allow_inf_nan=False,
                                 description="classification constant c_max (Eq. 6)")] = 2.0,
    intervals: Annotated[bool, Form(description="a 90 % interval for every fitted parameter in the "
                                                "report (about twice the fit's time)")] = False,
) -> JobOut:
    ply_centers = ply_centers or []
    if len(fibers) + len(ply_centers) > MAX_FILES:
        raise ApiError(422, "invalid", f"at most {MAX_FILES} files per fit", "fibers")
    options = {"plies": plies, "c_min": c_min, "c_max": c_max, "name": name, "material": material,
               "notes": notes}
    if intervals:
        options["intervals"] = True
    job, created = submit_fit(
        session, blobs, key.id, [(f.filename, f.file) for f in fibers],
        [(f.filename, f.file) for f in ply_centers], options, max_bytes=settings.max_upload_bytes,
        limits=UploadLimits.of(settings), enqueue=queue.fit)
    if not created:
        response.status_code = 200
    response.headers["Location"] = f"/fits/{job.id}"
    return job_out(job)


@router.get("/fits", response_model=JobPage, summary="Your fit jobs, newest first")
def list_fits(
    session: SessionDep, key: CurrentKey,
    state: Literal[tuple(s.value for s in JobState)] | None = None,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> JobPage:
    page = list_key_fits(session, key.id, state=state, limit=limit, offset=offset)
    return JobPage(items=[job_out(j) for j in page.rows], total=page.total, limit=limit, offset=offset)


@router.get("/fits/{job_id}", response_model=JobOut, summary="One of your fit jobs")
def get_fit(job_id: str, session: SessionDep, key: CurrentKey) -> JobOut:
    return job_out(get_key_fit(session, job_id, key.id))

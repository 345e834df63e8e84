"""Fit jobs: upload measured fibers, follow the fit, read the report.

``POST /fits`` validates every upload with the core reader before anything
is queued, stores the files in the blob store under generated names, writes
the job (state ``queued``) and its uploads in one transaction, then hands the
job id to the queue. The job row is the ledger; the queue carries only ids.
"""

from __future__ import annotations

import hashlib
import json
from typing import Annotated, Literal

import numpy as np
from fastapi import APIRouter, File, Form, Query, Response, UploadFile
from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError

from api.deps import BlobsDep, CurrentKey, SessionDep, SettingsDep
from api.errors import ERROR_RESPONSES, ApiError
from api.schemas import JobOut, JobPage, Text, UploadOut
from core.errors import FormatError
from core.model import MAX_PLIES
from store.blobs import BlobStore, BlobTooLarge
from store.models import FitJob, Upload

__all__ = ["router", "job_out"]

router = APIRouter(tags=["fits"], responses=ERROR_RESPONSES)

MAX_FILES = 64


def job_out(job: FitJob) -> JobOut:
    return JobOut(
        id=job.id, state=job.state, stage=job.stage, progress=job.progress, attempts=job.attempts,
        max_attempts=job.max_attempts, yarn_id=job.yarn_id, reason=job.reason, options=job.options,
        timings=job.timings, report=job.report, created_at=job.created_at, started_at=job.started_at,
        finished_at=job.finished_at, updated_at=job.updated_at,
        uploads=[UploadOut(role=u.role, position=u.position, name=u.original_name, size=u.size,
                           sha256=u.sha256) for u in job.uploads],
    )


def _read_curves(path, original_name: str):
    """The curves of an uploaded file, read by the core reader: the format from the file's
    name where it has a known extension, else detected from the content."""
    from core.formats import format_for_path, read_curves

    return read_curves(path, format_for_path(original_name))


def _check_curves(path, role: str, position: int, original_name: str) -> None:
    where = f"{role}[{position}] ({original_name!r})"
    try:
        curves = _read_curves(path, original_name)
    except FormatError as exc:
        msg = str(exc).replace(str(path), original_name)
        raise ApiError(422, "bad_file", f"{where}: {msg}", role) from None
    if len(curves) == 0 or curves.n_points == 0:
        raise ApiError(422, "bad_file", f"{where}: the file holds no curves", role)
    if not np.isfinite(curves.points).all():
        raise ApiError(422, "bad_file", f"{where}: the file has non-finite coordinates", role)


def _store(blobs: BlobStore, files: list[UploadFile], role: str, budget: list[int]) -> list[Upload]:
    uploads = []
    for position, f in enumerate(files):
        name = (f.filename or "").replace("\x00", "")[:255] or f"{role}-{position}"
        try:
            key, size, digest = blobs.put(f.file, max_bytes=budget[0])
        except BlobTooLarge as exc:
            raise ApiError(413, "too_large", f"the uploads exceed the limit of {exc.limit} bytes "
                           f"(at {role}[{position}] {name!r})", role) from None
        budget[0] -= size
        uploads.append(Upload(role=role, position=position, original_name=name, blob_key=key,
                              size=size, sha256=digest))
        if size == 0:
            raise ApiError(422, "bad_file", f"{role}[{position}] ({name!r}): the file is empty", role)
        _check_curves(blobs.path(key), role, position, name)
    return uploads


def _enqueue(job_id: str, settings, engine) -> None:
    """Hand the job to the queue on the app's broker. When the broker is unreachable
    :func:`worker.dispatch.enqueue` logs it and the job stays queued in the ledger, where a
    worker's periodic sweep finds it and enqueues it again."""
    from worker.dispatch import enqueue

    enqueue(job_id, settings=settings, engine=engine)


@router.post("/fits", status_code=202, response_model=JobOut,
             summary="Upload measured fibers and queue a fit",
             responses={200: {"model": JobOut, "description": "the same upload was already queued"}})
def create_fit(
    session: SessionDep,
    settings: SettingsDep,
    blobs: BlobsDep,
    key: CurrentKey,
    response: Response,
    fibers: Annotated[list[UploadFile], File(description="fiber-curve files (any format the core reads)")],
    ply_centers: Annotated[list[UploadFile] | None, File(description="optional ply-centre curves")] = None,
    plies: Annotated[int | None, Form(ge=1, le=MAX_PLIES, description="K, if known")] = None,
    name: Annotated[Text | None, Form(min_length=1, max_length=200)] = None,
    material: Annotated[Text | None, Form(max_length=100)] = None,
    notes: Annotated[Text, Form(max_length=10_000)] = "",
    c_min: Annotated[float, Form(gt=0, le=100, allow_inf_nan=False,
                                 description="classification constant c_min (Eq. 6)")] = 2.0,
    c_max: Annotated[float, Form(gt=0, le=100, allow_inf_nan=False,
                                 description="classification constant c_max (Eq. 6)")] = 2.0,
) -> JobOut:
    ply_centers = ply_centers or []
    if len(fibers) + len(ply_centers) > MAX_FILES:
        raise ApiError(422, "invalid", f"at most {MAX_FILES} files per fit", "fibers")
    budget = [settings.max_upload_bytes]
    uploads: list[Upload] = []
    try:
        uploads += _store(blobs, fibers, "fibers", budget)
        uploads += _store(blobs, ply_centers, "ply_centers", budget)
    except BaseException:
        for u in uploads:
            blobs.delete(u.blob_key)
        raise
    options = {"plies": plies, "c_min": c_min, "c_max": c_max, "name": name, "material": material,
               "notes": notes}
    input_hash = hashlib.sha256(json.dumps(
        {"files": [[u.role, u.sha256] for u in uploads], "options": options}, sort_keys=True
    ).encode()).hexdigest()

    existing = _find(session, key.id, input_hash)
    if existing is None:
        job = FitJob(owner_id=key.id, state="queued", input_hash=input_hash, options=options,
                     uploads=uploads)
        session.add(job)
        try:
            session.commit()
        except IntegrityError:  # the same upload arrived concurrently
            session.rollback()
            existing = _find(session, key.id, input_hash)
            if existing is None:
                raise
    if existing is not None:
        for u in uploads:
            blobs.delete(u.blob_key)
        response.status_code = 200
        response.headers["Location"] = f"/fits/{existing.id}"
        return job_out(existing)
    _enqueue(job.id, settings, session.get_bind())
    session.refresh(job)
    response.headers["Location"] = f"/fits/{job.id}"
    return job_out(job)


def _find(session, owner_id: str, input_hash: str) -> FitJob | None:
    return session.scalars(select(FitJob).where(FitJob.owner_id == owner_id,
                                                FitJob.input_hash == input_hash)).first()


@router.get("/fits", response_model=JobPage, summary="Your fit jobs, newest first")
def list_fits(
    session: SessionDep, key: CurrentKey,
    state: Literal["queued", "running", "succeeded", "failed"] | None = None,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> JobPage:
    q = select(FitJob).where(FitJob.owner_id == key.id)
    if state is not None:
        q = q.where(FitJob.state == state)
    total = session.scalar(select(func.count()).select_from(q.subquery()))
    rows = session.scalars(q.order_by(FitJob.created_at.desc(), FitJob.id).limit(limit).offset(offset))
    return JobPage(items=[job_out(j) for j in rows], total=total, limit=limit, offset=offset)


@router.get("/fits/{job_id}", response_model=JobOut, summary="One of your fit jobs")
def get_fit(job_id: str, session: SessionDep, key: CurrentKey) -> JobOut:
    job = session.get(FitJob, job_id) if len(job_id) <= 64 else None
    if job is None or job.owner_id != key.id:
        raise ApiError(404, "not_found", f"no fit job with id {job_id!r} for this API key", "job_id")
    return job_out(job)

"""Fit jobs: upload measured fibers, follow the fit, read the report.

``POST /fits`` stages every upload in the blob store's staging folder, checks
it there with the reader the worker uses (:mod:`store.uploads`), moves the
files in under generated names only when all are accepted (a refused upload
leaves nothing on disk), writes the job (state ``queued``) and its uploads in
one transaction, then hands the job id to the queue. The job row is the
ledger; the queue carries only ids.
"""

from __future__ import annotations

import hashlib
import json
from typing import Annotated, Literal

from fastapi import APIRouter, File, Form, Query, Response, UploadFile
from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError

from api.deps import BlobsDep, CurrentKey, SessionDep, SettingsDep
from api.errors import ERROR_RESPONSES, ApiError
from api.schemas import JobOut, JobPage, Text, UploadOut
from core.curves import Curves
from core.model import MAX_PLIES
from store.blobs import BlobStore, BlobTooLarge
from store.models import FitJob, Upload
from store.uploads import UploadLimits, UploadRefused, check_fibers, check_ply_centers, read_upload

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


def _stage(blobs: BlobStore, files: list[UploadFile], role: str, budget: list[int],
           limits: UploadLimits, staged: list) -> list[Curves]:
    """Stage and check each file of ``role``; appends ``(role, position, name, Staged)`` to
    ``staged`` as it goes (so the caller can discard them). Returns the ply-centre curves
    read (for :func:`store.uploads.check_ply_centers`); fiber curves are not kept."""
    curves = []
    for position, f in enumerate(files):
        name = (f.filename or "").replace("\x00", "")[:255] or f"{role}-{position}"
        try:
            st = blobs.stage(f.file, max_bytes=budget[0])
        except BlobTooLarge as exc:
            raise ApiError(413, "too_large", f"the uploads exceed the limit of {exc.limit} bytes "
                           f"(at {role}[{position}] {name!r})", role) from None
        staged.append((role, position, name, st))
        budget[0] -= st.size
        where = f"{role}[{position}] ({name!r})"
        if st.size == 0:
            raise ApiError(422, "bad_file", f"{where}: the file is empty", role)
        try:
            read = read_upload(st.path, name, where, limits)
            if role == "fibers":
                check_fibers(read, where, limits)  # and let it go: only centres are kept
            else:
                curves.append(read)
        except UploadRefused as exc:
            code = "too_large" if exc.status == 413 else "bad_file"
            raise ApiError(exc.status, code, str(exc), role) from None
    return curves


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
    limits = UploadLimits.of(settings)
    staged: list = []
    try:
        _stage(blobs, fibers, "fibers", budget, limits, staged)
        try:
            check_ply_centers(len(fibers), _stage(blobs, ply_centers, "ply_centers", budget, limits,
                                                  staged), plies)
        except UploadRefused as exc:
            raise ApiError(422, "bad_file", str(exc), "ply_centers") from None
        return _queue(session, settings, blobs, key, response, staged, {
            "plies": plies, "c_min": c_min, "c_max": c_max, "name": name, "material": material,
            "notes": notes})
    finally:
        for *_, st in staged:
            blobs.discard(st)  # a no-op for the files moved in


def _queue(session, settings, blobs: BlobStore, key, response: Response, staged: list,
           options: dict) -> JobOut:
    """The job of the accepted uploads: an existing one for the same input, else a new one
    (the staged files moved in), queued."""
    input_hash = hashlib.sha256(json.dumps(
        {"files": [[role, st.sha256] for role, _, _, st in staged], "options": options}, sort_keys=True
    ).encode()).hexdigest()
    existing = _find(session, key.id, input_hash)
    if existing is not None and existing.state == "succeeded" and existing.yarn_id is None:
        _forget(session, blobs, existing)  # its yarn was deleted: fit the upload again
        existing = None
    if existing is None:
        uploads = [Upload(role=role, position=position, original_name=name,
                          blob_key=blobs.commit(st), size=st.size, sha256=st.sha256)
                   for role, position, name, st in staged]
        job = FitJob(owner_id=key.id, state="queued", input_hash=input_hash, options=options,
                     uploads=uploads)
        session.add(job)
        try:
            session.commit()
        except IntegrityError:  # the same upload arrived concurrently
            session.rollback()
            for u in uploads:
                blobs.delete(u.blob_key)
            existing = _find(session, key.id, input_hash)
            if existing is None:
                raise
    if existing is not None:
        response.status_code = 200
        response.headers["Location"] = f"/fits/{existing.id}"
        return job_out(existing)
    _enqueue(job.id, settings, session.get_bind())
    session.refresh(job)
    response.headers["Location"] = f"/fits/{job.id}"
    return job_out(job)


def _forget(session, blobs: BlobStore, job: FitJob) -> None:
    """Delete a finished job whose yarn is gone, with its uploads and their files."""
    keys = [u.blob_key for u in job.uploads]
    session.delete(job)
    session.commit()
    for k in keys:
        blobs.delete(k)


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

"""Textile jobs: the plan of a job's work units, the unit task, and the units' sweep.

A job is planned by a worker first (:mod:`worker.textile_plan`), which adds
the unit rows and sends the units.

A textile job populates yarn centre curves with fibers (:mod:`core.textile`)
and writes one geometry file. The curves are split into *runs* of consecutive
curves that share a yarn; each run is a textile of its own
(:func:`core.textile.make_textile`, the job's seed: a curve's yarn is seeded
by the seed and the curve's own points, so a job is exactly
``yarnfit textile --seed seed`` however its yarns split it), cut into work
units by :func:`core.textile.split_plan`. The file is::

    header + unit 0 + unit 1 + ... + unit n-2 + trailer (unit n-1)

made by :func:`core.export.export`'s parts: the header is built from the
whole plan's per-fiber counts, unit ``i`` holds the part of vertices
``start .. stop-1`` (the bytes the single-process writer puts there) and the
last unit is the format's footer (OBJ ``l`` lines, PLY curve records; empty
for BCC and the other text formats).

USD (``usd``, crate) is no concatenation of parts: each unit writes its
vertices as float32 rows (12 bytes a vertex, :func:`unit_bytes`) to a blob
the file does not include (the unit adds 0 bytes to it), and the last unit
is the *merge* unit: it runs once every other unit is done (the worker that
completes the last of them sends it; sent earlier, by the sweep, it waits
unclaimed) and writes the whole file from the rows with the command line's
writer (:meth:`core.export.GeometryFile.usd_chunks` over
:class:`core.export.RowFiles`: one prim per yarn, a yarn's points in memory
at a time), then removes the rows. The header is empty.

The queue carries ``(job id, unit index)`` only; the states of the
``textile_units`` rows and of their job are :mod:`store.jobs.unit`'s and
:mod:`store.jobs.textile`'s. :func:`run_unit` claims a unit
(:func:`store.jobs.unit.claim`), computes its bytes while its lease is renewed,
and records them (:func:`store.jobs.unit.complete`, which finishes the job with
its last unit); :func:`sweep` (every worker, every ``sweep_interval_s``) puts
back units whose worker died (lease expired) and re-sends units whose message
the broker lost.
"""

from __future__ import annotations

import io
import logging
import time
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import datetime

import numpy as np
from celery.signals import worker_ready, worker_shutdown
from sqlalchemy import Engine, select
from sqlalchemy.orm import Session

from core.curves import Curves
from core.errors import YarnfitError
from core.export import BLOCK_POINTS, Geometry, GeometryFile, RowFiles
from core.textile import Unit, load_centre_curves, make_textile, split_plan, unit_chunks
from core.textile.populate import Textile, plan_made_textiles, yarn_radius
from core.textile.yarns import runs_centre
from store.blobs import BlobStore
from store.db import get_engine
from store.jobs import textile as textile_jobs
from store.jobs import unit as textile_units
from store.jobs.lease import new_lease_owner
from store.models import TextileJob, TextileState, TextileUnit, UnitState
from store.settings import Settings, get_settings
from store.textile_jobs import fiber_yarns, job_runs, plan_arrays
from worker.app import app, app_for
from worker.broker import TEXTILE_QUEUE, TEXTILE_TASK, send
from worker.dispatch import Sweeper, queue_size
from worker.outcome import Outcome

__all__ = ["JobPlan", "PlannedUnit", "plan_job", "pack_units", "unit_pieces", "run_textiles",
           "yarn_radius", "header_bytes", "unit_bytes", "keep_inputs", "UnitStopped",
           "run_unit", "enqueue_unit", "sweep", "textile_unit_task",
           "TRAILER_RUN", "USD", "merge_bytes", "job_options"]

log = logging.getLogger(__name__)

#: The ``run`` of the trailer unit (it belongs to no run of curves).
TRAILER_RUN = -1
#: The format whose file the merge unit writes from the other units' rows (see the module).
USD = "usd"


def run_textiles(curves: Curves, options: dict, stop=None) -> list[Textile]:
    """One :class:`~core.textile.populate.Textile` per run of a job's ``options``
    (:func:`store.textile_jobs.job_runs`; nothing generated); ``stop()``, if given, is called
    before each run (tens of thousands of runs take a minute) and may raise to end it."""
    runs = job_runs(options)
    params = runs.yarn_params
    out = []
    for a, b, y in runs.map.runs():
        if stop is not None:
            stop()
        out.append(make_textile(curves.select(np.arange(a, b)), params[y], spacing=options["spacing"],
                                seed=runs.seed, scale=runs.scales[y], perturb=options["perturb"]))
    return out


@dataclass(frozen=True)
class PlannedUnit:
    """A work unit of a job: its run, its description and its place in the whole output."""

    run: int
    spec: dict
    start: int
    stop: int


@dataclass(frozen=True)
class JobPlan:
    """Every unit of a job and the per-fiber arrays its file is built from: vertex ``counts``,
    ``ply``, ``kind`` (:func:`core.export.fiber_kinds`), the centre ``curve`` each follows and
    its ``yarn`` (an index into ``yarn_ids``, the runs' yarn ids in order of first use)."""

    units: list[PlannedUnit]
    counts: np.ndarray
    ply: np.ndarray
    kind: np.ndarray
    curve: np.ndarray
    yarn: np.ndarray
    yarn_ids: np.ndarray

    @property
    def n_vertices(self) -> int:
        return int(self.counts.sum())

    @property
    def arrays(self) -> dict[str, np.ndarray]:
        return {"counts": self.counts, "ply": self.ply, "kind": self.kind, "curve": self.curve,
                "yarn": self.yarn, "yarn_ids": self.yarn_ids}

    def arrays_npz(self) -> bytes:
        buf = io.BytesIO()
        np.savez(buf, **self.arrays)
        return buf.getvalue()


def plan_job(textiles: list[Textile], unit_vertices: int, max_vertices: int, jobs: int = 1,
             run_yarns: list[str] | None = None, stop=None) -> JobPlan:
    """Plan the fibers of every run (:func:`run_textiles`; the yarns of all their curves shared by
    ``jobs`` processes, :func:`core.textile.populate.plan_made_textiles`) and cut them into units of
    about ``unit_vertices`` vertices, plus the trailer unit; ``run_yarns`` names each run's yarn
    (default: one yarn called ``yarn``); ``stop()``, called before each curve and its plies (or
    about every half second while several processes plan), may raise to end the planning (the job
    was cancelled).

    Raises :class:`core.errors.ParameterError` for settings the generator refuses.
    """
    run_yarns = ["yarn"] * len(textiles) if run_yarns is None else list(run_yarns)
    yarn_ids = list(dict.fromkeys(run_yarns))
    pieces, parts = [], []
    offset = first_curve = 0
    plans = plan_made_textiles(textiles, max_vertices=max_vertices, jobs=jobs, stop=stop)
    for r, (textile, plan) in enumerate(zip(textiles, plans)):
        for u in split_plan(plan, unit_vertices):
            pieces.append(PlannedUnit(r, u.to_json(), offset + u.start, offset + u.stop))
        parts.append((plan.counts, plan.ply, plan.fiber_kind, plan.yarn + first_curve,
                      np.full(len(plan.counts), yarn_ids.index(run_yarns[r]), np.int32)))
        offset += plan.n_points
        first_curve += len(textile)
    units = pack_units(pieces, unit_vertices)
    units.append(PlannedUnit(TRAILER_RUN, {}, offset, offset))
    counts, ply, kind, curve, yarn = (np.concatenate(x) for x in zip(*parts))
    return JobPlan(units, counts.astype(np.int64), ply, kind, curve.astype(np.int64), yarn,
                   np.array(yarn_ids, dtype=str))


def pack_units(pieces: list[PlannedUnit], unit_vertices: int) -> list[PlannedUnit]:
    """Consecutive pieces of the runs' units gathered into units of at most ``unit_vertices``
    vertices (a piece over it is a unit alone), so that a textile whose curves alternate yarns
    (a run, and so a piece, per curve) makes as few units as one of a single yarn.

    A unit of one piece is that piece; one of several has ``run`` its first piece's and
    ``spec`` ``{"pieces": [{"run": r, "unit": spec}, ...]}``, the pieces in file order.

    Parameters
    ----------
    pieces : list of PlannedUnit
        The units of each run, in file order.
    unit_vertices : int
        The vertex budget of a unit.

    Returns
    -------
    list of PlannedUnit
        The units, in file order.
    """
    out, group = [], []

    def flush():
        if len(group) == 1:
            out.append(group[0])
        elif group:
            spec = {"pieces": [{"run": p.run, "unit": p.spec} for p in group]}
            out.append(PlannedUnit(group[0].run, spec, group[0].start, group[-1].stop))
        group.clear()

    for piece in pieces:
        if group and piece.stop - group[0].start > unit_vertices:
            flush()
        group.append(piece)
    flush()
    return out


def unit_pieces(unit: TextileUnit | PlannedUnit) -> list[tuple[int, Unit]]:
    """The ``(run, core unit)`` pieces of a job's unit, in file order (see :func:`pack_units`)."""
    if "pieces" in unit.spec:
        return [(p["run"], Unit.from_json(p["unit"])) for p in unit.spec["pieces"]]
    return [(unit.run, Unit.from_json(unit.spec))]


class _Sequential:
    """``points(a, b)`` over a unit's vertices, read in order from :func:`core.textile.unit_chunks`
    of each of its pieces."""

    def __init__(self, textiles: list[Textile], pieces: list[tuple[int, Unit]], start: int):
        self.chunks = (block for run, u in pieces for block in unit_chunks(textiles[run], u))
        self.position, self.left = start, np.empty((0, 3))

    def __call__(self, a: int, b: int) -> np.ndarray:
        if a != self.position:
            raise ValueError(f"unit vertices are read in order: asked for {a}, next is {self.position}")
        parts, have = [self.left], len(self.left)
        while have < b - a:
            block = next(self.chunks)
            parts.append(block)
            have += len(block)
        rows = np.concatenate(parts)
        self.left, self.position = rows[b - a:], b
        return rows[:b - a]


def _no_points(a: int, b: int) -> np.ndarray:
    raise ValueError("the header and trailer of a textile job need no vertices")


def job_options(fmt: str, options: dict) -> dict:
    """The writer options of a job's file: ``radius`` (the fiber radius, cm, one number or one per
    yarn id) for USD and Mitsuba, from the job's ``options['fiber_radius']``."""
    radius = options.get("fiber_radius")
    return {"radius": radius} if radius is not None and fmt in (USD, "mitsuba") else {}


def job_file(fmt: str, arrays, points=_no_points, options: dict | None = None,
             centre: tuple | None = None) -> GeometryFile:
    """The job's file (:func:`core.export.export`'s :class:`~core.export.GeometryFile`) over the
    plan's per-fiber arrays, its vertices from ``points(a, b)`` (a plan made before fibers
    carried their yarn labels them all ``yarn``); ``options`` the job's, ``centre`` (USD) the
    centre curves, each one's yarn and outer diameter (:func:`core.textile.yarns.runs_centre`)."""
    yarn, ids = fiber_yarns(arrays)
    centre = centre or (None, None, None)
    return GeometryFile(Geometry(arrays["counts"], points, None, arrays["ply"], arrays["kind"],
                                 arrays["curve"], yarn, ids, *centre), fmt,
                        job_options(fmt, options or {}))


def header_bytes(fmt: str, arrays, options: dict | None = None) -> tuple[bytes, int | None]:
    """The file's header and the exact size of the whole file (None when the format does not fix
    it); USD has none (its merge unit writes the whole file)."""
    if fmt == USD:
        return b"", None
    file = job_file(fmt, arrays, options=options)
    return file.header(), file.size


def unit_bytes(fmt: str, arrays, textiles: list[Textile], unit: TextileUnit | PlannedUnit,
               options: dict | None = None) -> Iterator[bytes]:
    """The encoded bytes of one unit, computed alone (see the module docstring): a USD job's units
    give their vertices' float32 rows (not its merge unit: :func:`merge_bytes`)."""
    if unit.run == TRAILER_RUN:
        if fmt == USD:
            raise ValueError("a USD job's merge unit is made from the other units' rows (merge_bytes)")
        yield job_file(fmt, arrays, options=options).footer()
        return
    points = _Sequential(textiles, unit_pieces(unit), unit.start)
    if fmt == USD:
        for a in range(unit.start, unit.stop, BLOCK_POINTS):
            yield np.ascontiguousarray(points(a, min(a + BLOCK_POINTS, unit.stop)), "<f4").tobytes()
        return
    yield from job_file(fmt, arrays, points, options).part(unit.start, unit.stop)


def merge_bytes(arrays, textiles: list[Textile], options: dict, rows: list) -> Iterator[bytes]:
    """A USD job's file from its units' rows (the paths of their blobs, in order), written as
    ``yarnfit textile -o x.usdc`` writes it."""
    centre = runs_centre(textiles, job_runs(options).map.run_yarns, arrays["yarn_ids"])
    file = job_file(USD, arrays, options=options, centre=centre)
    yield from file.usd_chunks(RowFiles(rows))


# -- the queue ------------------------------------------------------------------------------

def enqueue_unit(job_id: str, index: int, celery=None, countdown: float | None = None) -> bool:
    """Send unit ``index`` of ``job_id`` to the textile queue; False (logged) when the broker is
    unreachable (the unit stays queued in its row and a worker's sweep sends it again)."""
    return send(celery or app, TEXTILE_TASK, [job_id, index], f"textile unit {job_id}/{index}",
                queue=TEXTILE_QUEUE, countdown=countdown)


def sweep(engine: Engine, celery=None, grace_s: float = 15.0, now: datetime | None = None) -> list:
    """Put back units whose worker died and re-send units whose message was lost
    (:func:`store.jobs.unit.sweep`, over the textile queue); returns those sent.

    * ``running`` with an expired lease: back to ``queued`` and sent again (the job fails
      once a unit has used :data:`~store.jobs.unit.MAX_UNIT_ATTEMPTS`);
    * ``queued`` and last sent more than ``grace_s`` ago while the textile queue is empty,
      or more than 10 minutes ago whatever it holds: sent again.
    """
    result = textile_units.sweep(engine, send=lambda key: enqueue_unit(*key, celery),
                                 queue_empty=lambda: queue_size(celery or app, queue=TEXTILE_QUEUE) == 0,
                                 grace_s=grace_s, now=now)
    return result.expired + result.lost


# -- the task -------------------------------------------------------------------------------

_inputs: dict[str, tuple] = {}


def keep_inputs(job_id: str, textiles: list[Textile], arrays: dict[str, np.ndarray]) -> None:
    """Keep a job's run textiles and plan arrays for its units in this process (the planner's)."""
    _inputs.clear()
    _inputs[job_id] = (textiles, arrays)


def _job_inputs(job: TextileJob, blobs: BlobStore) -> tuple:
    """The job's run textiles and plan arrays, kept for the last job this process worked on
    (its next units need them again; reading the curves is the slow part)."""
    if job.id not in _inputs:
        _inputs.clear()
        curves = load_centre_curves(blobs.path(job.upload_blob), job.options["spacing"], name=job.upload_name)
        arrays = plan_arrays(blobs.path(job.plan_blob))
        _inputs[job.id] = (run_textiles(curves, job.options), arrays)
    return _inputs[job.id]


def run_unit(job_id: str, index: int, settings: Settings | None = None) -> Outcome:
    """Compute unit ``index`` of job ``job_id`` and record it; returns ``succeeded``, ``failed``,
    ``retry``, ``stopped`` (the job was cancelled or deleted, or the lease lost, while it ran:
    checked between blocks, about every second) or ``skipped`` (done already, held by another
    worker, or the job is gone), or ``waiting`` (a USD job's merge unit sent before the other
    units are done: left queued, unclaimed)."""
    settings = settings or get_settings()
    engine = get_engine(settings.database_url)
    owner = new_lease_owner()
    blobs = BlobStore(settings.blob_dir)
    merge = _merge_index(engine, job_id)
    if index == merge and _rows_of(engine, job_id, merge) is None:
        return Outcome.WAITING
    key = textile_units.claim(engine, blobs, job_id, index, owner, settings.lease_seconds)
    if key is None:
        return Outcome.SKIPPED
    started = time.monotonic()
    rows = None
    try:
        with Session(engine, expire_on_commit=False) as session:
            job = session.get(TextileJob, job_id)
            unit = session.get(TextileUnit, (job_id, index))
            if job is None or unit is None:
                return Outcome.SKIPPED
            session.expunge_all()
        with textile_units.heartbeat(engine, job_id, index, owner, settings.lease_seconds) as beat:
            textiles, arrays = _job_inputs(job, blobs)
            if index == merge:
                rows = _rows_of(engine, job_id, merge)
                made = merge_bytes(arrays, textiles, job.options, [blobs.path(k) for k in rows])
            else:
                made = unit_bytes(job.format, arrays, textiles, unit, job.options)
            blob = blobs.put(_watched(made, _Stop(engine, job_id, beat.lost)), key=key)
    except UnitStopped as exc:
        log.info("textile unit %s/%d stopped: %s", job_id, index, exc)
        return Outcome.STOPPED
    except YarnfitError as exc:
        textile_jobs.fail(engine, job_id, f"work unit {index}: {exc}")
        log.info("textile job %s failed at unit %d: %s", job_id, index, exc)
        return Outcome.FAILED
    except Exception as exc:
        log.exception("textile unit %s/%d failed", job_id, index)
        return _retry_or_fail(engine, job_id, index, owner, exc, app_for(settings))
    # a USD job's rows are no part of its file: they add no bytes to it
    recorded = (blob[0], 0, blob[2]) if merge is not None and index != merge else blob
    if not textile_units.complete(engine, job_id, index, owner, recorded, unit.stop - unit.start,
                                  time.monotonic() - started):
        blobs.delete(blob[0])
        return Outcome.SKIPPED
    if rows is not None:   # the file is made: its rows are needed no more
        for k in rows:
            blobs.delete(k)
    elif merge is not None and _rows_of(engine, job_id, merge) is not None:
        enqueue_unit(job_id, merge, app_for(settings))
    return Outcome.SUCCEEDED


def _merge_index(engine: Engine, job_id: str) -> int | None:
    """The index of job ``job_id``'s merge unit (its last) when it writes USD, else None."""
    with Session(engine) as session:
        row = session.execute(select(TextileJob.format, TextileJob.n_units)
                              .where(TextileJob.id == job_id)).first()
    return row[1] - 1 if row is not None and row[0] == USD and row[1] > 0 else None


def _rows_of(engine: Engine, job_id: str, merge: int) -> list[str] | None:
    """The blob keys of the rows of a USD job's units, in order, once all are done (else None)."""
    with Session(engine) as session:
        units = session.execute(select(TextileUnit.state, TextileUnit.blob_key)
                                .where(TextileUnit.job_id == job_id, TextileUnit.index != merge)
                                .order_by(TextileUnit.index)).all()
    if not units or any(state != UnitState.DONE for state, _ in units):
        return None
    return [k for _, k in units]


class UnitStopped(Exception):
    """A unit's work is no longer wanted: its job was cancelled or deleted, or its lease lost."""


class _Stop:
    """Called between a unit's blocks: raises :class:`UnitStopped` once the lease is lost or the job
    no longer runs (looked up at most every ``every`` seconds, and always when ``force``)."""

    def __init__(self, engine: Engine, job_id: str, lost, every: float = 1.0):
        self.engine, self.job_id, self.lost, self.every = engine, job_id, lost, every
        self.checked = time.monotonic()

    def __call__(self, force: bool = False) -> None:
        if self.lost.is_set():
            raise UnitStopped("its lease was taken over by another worker")
        if not force and time.monotonic() - self.checked < self.every:
            return
        self.checked = time.monotonic()
        with Session(self.engine) as session:
            state = session.scalar(select(TextileJob.state).where(TextileJob.id == self.job_id))
        if state != TextileState.RUNNING:
            raise UnitStopped(f"its job is {state or 'deleted'}")


def _watched(blocks: Iterator[bytes], stop: _Stop) -> Iterator[bytes]:
    """``blocks``, with ``stop()`` called before each one and once more after the last, looked up
    whatever the time, so that a unit shorter than the check interval never completes into a
    cancelled job (the blob store removes a blob left partial)."""
    for block in blocks:
        stop()
        yield block
    stop(force=True)


def _retry_or_fail(engine: Engine, job_id: str, index: int, owner: str, exc: Exception, celery) -> Outcome:
    """After an internal error: run the unit again shortly, or fail it and its job once it has used
    :data:`~store.jobs.unit.MAX_UNIT_ATTEMPTS` (:func:`store.jobs.unit.retry`)."""
    state = textile_units.retry(engine, job_id, index, owner,
                                f"work unit {index}: internal error: {type(exc).__name__}: {exc}")
    if state == UnitState.QUEUED:
        enqueue_unit(job_id, index, celery, countdown=2.0)
    return {UnitState.QUEUED: Outcome.RETRY, UnitState.FAILED: Outcome.FAILED}.get(state, Outcome.SKIPPED)


@app.task(name=TEXTILE_TASK)
def textile_unit_task(job_id: str, index: int) -> str:
    """Compute one textile work unit (see :func:`run_unit`); returns the outcome's name."""
    return run_unit(job_id, index).value


_sweeper: Sweeper | None = None


@worker_ready.connect
def _start_sweeper(**_kwargs) -> None:
    """Every worker sweeps the textile units (see :func:`sweep`)."""
    global _sweeper
    settings = get_settings()
    _sweeper = Sweeper(get_engine(settings.database_url), app, settings.sweep_interval_s, sweep_fn=sweep)
    _sweeper.start()


@worker_shutdown.connect
def _stop_sweeper(**_kwargs) -> None:
    if _sweeper is not None:
        _sweeper.stop()

"""A small typed client of the yarnfit HTTP API, over httpx and NumPy only.

Usable from any script (it does not need Blender or the yarnfit package)::

    from yarnfit_blender.client import YarnfitClient, encode_bcc

    api = YarnfitClient("http://127.0.0.1:8000", key="yf_...")
    cotton = next(y for y in api.yarns() if y.name == "cotton1")
    fibers = api.yarn_fibers(cotton.id, length=1.0)           # a straight yarn
    job = api.submit_textile(encode_bcc(counts, points, closed), yarn=cotton.id)
    job = api.wait_textile(job.id, progress=lambda s: print(s.units_done, "/", s.units))
    textile = api.textile_fibers(job.id)                      # counts, points of every fiber

Geometry travels as BCC (Cem Yuksel's Binary Curve Collection: a 64-byte header,
then per curve an int32 count, negative for a closed loop, and float32 x, y, z).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path

import httpx
import numpy as np

__all__ = ["YarnfitClient", "ApiError", "Yarn", "TextileStatus", "Fibers", "parse_bcc", "encode_bcc"]

_BCC_HEADER = 64


class ApiError(Exception):
    """The service answered with an error: its HTTP ``status``, ``code`` and ``message``."""

    def __init__(self, status: int, code: str, message: str):
        super().__init__(f"{status} {code}: {message}")
        self.status, self.code, self.message = status, code, message


@dataclass(frozen=True)
class Yarn:
    """A yarn of the library (its parameters stay on the server)."""

    id: str
    name: str
    material: str | None
    source: str


@dataclass(frozen=True)
class TextileStatus:
    """Where a textile job stands (``GET /textiles/{id}``)."""

    id: str
    state: str
    format: str
    curves: int
    fibers: int | None  # None until a worker has planned the job
    vertices: int | None
    units: int | None
    units_done: int
    vertices_done: int
    bytes: int
    total_bytes: int | None
    progress: float
    eta_s: float | None
    reason: str | None

    @property
    def finished(self) -> bool:
        return self.state in ("succeeded", "failed")

    @classmethod
    def from_json(cls, data: dict) -> TextileStatus:
        return cls(**{f.name: data[f.name] for f in fields(cls)})


@dataclass(frozen=True)
class Fibers:
    """Curves as one ``(N, 3)`` float32 point array with per-curve counts and loop flags."""

    counts: np.ndarray
    points: np.ndarray
    closed: np.ndarray

    def __len__(self) -> int:
        return len(self.counts)


def parse_bcc(data: bytes) -> Fibers:
    """The curves of a BCC file (points as stored: control points of the file's curve type)."""
    if len(data) < _BCC_HEADER or data[:3] != b"BCC" or data[3] != 0x44:
        raise ValueError("not a BCC file with 4-byte integers and floats")
    n_curves, n_points = (int(v) for v in np.frombuffer(data, "<u8", 2, 8))
    words = np.frombuffer(data, "<i4", offset=_BCC_HEADER)
    if len(words) != n_curves + 3 * n_points:
        raise ValueError(f"BCC header claims {n_curves} curves and {n_points} points; the body disagrees")
    counts = np.empty(n_curves, np.int64)
    pos = 0
    for c in range(n_curves):
        counts[c] = words[pos]
        pos += 1 + 3 * abs(int(words[pos]))
    closed = counts < 0
    counts = np.abs(counts)
    heads = np.cumsum(np.concatenate([[0], 1 + 3 * counts[:-1]])) if n_curves else np.zeros(0, np.int64)
    keep = np.ones(len(words), bool)
    keep[heads] = False
    points = words[keep].view("<f4").reshape(-1, 3)
    return Fibers(counts, points, closed)


def encode_bcc(counts, points, closed=None, curve_type: str = "PL") -> bytes:
    """A BCC file of polylines (or ``C0``/``BS`` control points) from counts and ``(N, 3)`` points."""
    counts = np.asarray(counts, np.int64)
    points = np.ascontiguousarray(points, "<f4").reshape(-1, 3)
    closed = np.zeros(len(counts), bool) if closed is None else np.asarray(closed, bool)
    if counts.sum() != len(points):
        raise ValueError(f"counts add up to {counts.sum()} points, {len(points)} given")
    head = bytearray(_BCC_HEADER)
    head[0:4] = b"BCC\x44"
    head[4:6] = curve_type.encode()
    head[6], head[7] = 3, 1
    head[8:24] = np.array([len(counts), len(points)], "<u8").tobytes()
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    words = np.empty(len(counts) + 3 * len(points), "<u4")
    at = starts * 3 + np.arange(len(counts))
    body = np.ones(len(words), bool)
    body[at] = False
    words[at] = np.where(closed, -counts, counts).astype("<i4").view("<u4")
    words[body] = points.view("<u4").ravel()
    return bytes(head) + words.tobytes()


class YarnfitClient:
    """The yarnfit API at ``server`` (``http://host:port``), writing with API key ``key``."""

    def __init__(self, server: str, key: str | None = None, timeout: float = 120.0,
                 transport: httpx.BaseTransport | None = None):
        headers = {"X-API-Key": key} if key else {}
        self.http = httpx.Client(base_url=server.rstrip("/"), headers=headers, timeout=timeout,
                                 transport=transport)

    def close(self) -> None:
        self.http.close()

    def __enter__(self) -> YarnfitClient:
        return self

    def __exit__(self, *_exc) -> None:
        self.close()

    def _check(self, r: httpx.Response) -> httpx.Response:
        if r.status_code >= 400:
            try:
                err = r.json()["error"]
                raise ApiError(r.status_code, err.get("code", "error"), err.get("message", r.text))
            except (ValueError, KeyError, TypeError):
                raise ApiError(r.status_code, "error", r.text[:500]) from None
        return r

    # -- the library ----------------------------------------------------------------------
    def yarns(self, name: str | None = None, material: str | None = None,
              source: str | None = None) -> list[Yarn]:
        """Every yarn of the library matching the filters (all pages)."""
        out: list[Yarn] = []
        query = {k: v for k, v in (("name", name), ("material", material), ("source", source)) if v}
        while True:
            r = self.http.get("/yarns", params={**query, "limit": 200, "offset": len(out)})
            page = self._check(r).json()
            out += [Yarn(y["id"], y["name"], y["material"], y["source"]) for y in page["items"]]
            if len(out) >= page["total"] or not page["items"]:
                return out

    def yarn_fibers(self, yarn_id: str, length: float = 1.0, spacing: float = 0.01, seed: int = 1) -> Fibers:
        """The fibers of a straight sample of a yarn, ``length`` cm along z."""
        query = {"length": length, "spacing": spacing, "seed": seed, "format": "bcc"}
        r = self._check(self.http.get(f"/yarns/{yarn_id}/geometry", params=query))
        return parse_bcc(r.content)

    # -- textile jobs -----------------------------------------------------------------------
    def submit_textile(self, curves: bytes, *, yarn: str | None = None, yarns: dict[int, str] | None = None,
                       filename: str = "curves.bcc", spacing: float = 0.01, seed: int = 0,
                       scale: float | None = None, yarn_radius: float | None = None,
                       format: str = "bcc") -> TextileStatus:
        """Queue the population of yarn centre curves (a BCC, OBJ or txt file's bytes, in cm)."""
        form: dict[str, str] = {"spacing": str(spacing), "seed": str(seed), "format": format}
        if yarn is not None:
            form["yarn"] = yarn
        if yarns:
            form["yarns"] = json.dumps({str(k): v for k, v in yarns.items()})
        if scale is not None:
            form["scale"] = str(scale)
        if yarn_radius is not None:
            form["yarn_radius"] = str(yarn_radius)
        r = self.http.post("/textiles", data=form, files={"curves": (filename, curves)})
        return TextileStatus.from_json(self._check(r).json())

    def textile(self, job_id: str) -> TextileStatus:
        return TextileStatus.from_json(self._check(self.http.get(f"/textiles/{job_id}")).json())

    def wait_textile(self, job_id: str, poll_s: float = 0.5, timeout_s: float | None = None,
                     progress: Callable[[TextileStatus], None] | None = None) -> TextileStatus:
        """Poll until the job has finished; ``progress`` sees every status. Raises :class:`ApiError`
        when the job failed, TimeoutError after ``timeout_s``."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            status = self.textile(job_id)
            if progress is not None:
                progress(status)
            if status.state == "failed":
                raise ApiError(422, "job_failed", status.reason or "the textile job failed")
            if status.state == "succeeded":
                return status
            if deadline is not None and time.monotonic() > deadline:
                raise TimeoutError(f"textile job {job_id} not finished after {timeout_s} s")
            time.sleep(poll_s)

    def download_textile(self, job_id: str, path: str | os.PathLike, chunk: int = 1 << 20) -> int:
        """Download the job's file to ``path``, resuming a partial download of the same file
        (``Range`` with ``If-Range`` on the ETag kept beside it); returns its size."""
        path, tag_path = Path(path), Path(f"{path}.etag")
        have = path.stat().st_size if path.exists() and tag_path.exists() else 0
        headers = {"Range": f"bytes={have}-", "If-Range": tag_path.read_text()} if have else {}
        with self.http.stream("GET", f"/textiles/{job_id}/geometry", headers=headers) as r:
            if r.status_code == 416:  # already complete
                tag_path.unlink(missing_ok=True)
                return have
            if r.status_code >= 400:
                r.read()
                self._check(r)
            mode = "ab" if r.status_code == 206 else "wb"
            tag_path.write_text(r.headers["etag"])
            with open(path, mode) as out:
                for part in r.iter_bytes(chunk):
                    out.write(part)
        tag_path.unlink(missing_ok=True)
        return path.stat().st_size

    def textile_fibers(self, job_id: str, path: str | os.PathLike | None = None) -> Fibers:
        """The fibers of a finished BCC textile job (downloaded to ``path``, or a temporary file)."""
        import tempfile

        if path is not None:
            self.download_textile(job_id, path)
            return parse_bcc(Path(path).read_bytes())
        with tempfile.TemporaryDirectory() as tmp:
            target = Path(tmp) / "textile.bcc"
            self.download_textile(job_id, target)
            return parse_bcc(target.read_bytes())

    def delete_textile(self, job_id: str) -> None:
        self._check(self.http.delete(f"/textiles/{job_id}"))

"""Content store for uploaded files, under generated names only.

:class:`BlobStore` keeps each blob as a file named by a fresh random key in
a two-level folder tree; user-supplied names never reach the file system.
"""

from __future__ import annotations

import hashlib
import os
import re
import uuid
from collections.abc import Iterable
from pathlib import Path
from typing import BinaryIO

__all__ = ["BlobStore", "BlobTooLarge"]

_KEY = re.compile(r"^[0-9a-f]{32}$")
_CHUNK = 1 << 20


class BlobTooLarge(Exception):
    """A blob passed the store's size limit while it was being written."""

    def __init__(self, limit: int):
        super().__init__(f"file is larger than the limit of {limit} bytes")
        self.limit = limit


class BlobStore:
    """Blobs as files under ``root``, keyed by random 32-hex-digit names."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

    def path(self, key: str) -> Path:
        """Where blob ``key`` lives; ``key`` must be one this store generated."""
        if not _KEY.match(key):
            raise KeyError(f"not a blob key: {key!r}")
        return self.root / key[:2] / key

    def put(self, stream: BinaryIO | Iterable[bytes], max_bytes: int | None = None,
            key: str | None = None) -> tuple[str, int, str]:
        """Copy ``stream`` (a binary file or an iterable of byte chunks) into a new blob
        (under ``key`` when given: a fresh :meth:`new_key` recorded before the write).

        Returns ``(key, size, sha256 hex)``. Raises :class:`BlobTooLarge` (and keeps
        nothing) once more than ``max_bytes`` arrived; memory stays at one chunk.
        """
        key = key or self.new_key()
        dest = self.path(key)
        dest.parent.mkdir(parents=True, exist_ok=True)
        tmp = dest.with_suffix(".part")
        digest = hashlib.sha256()
        size = 0
        chunks = iter(lambda: stream.read(_CHUNK), b"") if hasattr(stream, "read") else iter(stream)
        try:
            with open(tmp, "wb") as out:
                for chunk in chunks:
                    size += len(chunk)
                    if max_bytes is not None and size > max_bytes:
                        raise BlobTooLarge(max_bytes)
                    digest.update(chunk)
                    out.write(chunk)
            os.replace(tmp, dest)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        return key, size, digest.hexdigest()

    def open(self, key: str) -> BinaryIO:
        return open(self.path(key), "rb")

    def read_bytes(self, key: str) -> bytes:
        return self.path(key).read_bytes()

    @staticmethod
    def new_key() -> str:
        """A fresh random blob key."""
        return uuid.uuid4().hex

    def delete(self, key: str) -> None:
        """Remove blob ``key``, and what is left of a write of it that was cut short."""
        path = self.path(key)
        path.unlink(missing_ok=True)
        path.with_suffix(".part").unlink(missing_ok=True)

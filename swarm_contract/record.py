"""The run record: one file, a stream of msgpack maps, each with a ``type``.

The format is documented in docs/record-format.md. The writer appends and flushes every entry as
it happens, so a record whose writer died mid-run still reads back up to its last whole entry;
the reader says so (``truncated``) instead of failing. Readers skip types they do not know.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO
from collections.abc import Iterator

import msgpack
import numpy as np
from swarm_contract.errors import BadInput

FORMAT = "quietswarm-record"
VERSION = 1


class RecordError(BadInput):
    pass


class RecordWriter:
    """Append-only writer; every ``write`` reaches the OS before it returns."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file: BinaryIO | None = open(self.path, "wb")
        except OSError as exc:
            raise RecordError(f"{self.path}: cannot write the record here ({exc.strerror})") from None
        self._packer = msgpack.Packer(use_bin_type=True)

    def write(self, entry: dict[str, Any]) -> None:
        if self._file is None:
            raise RecordError(f"{self.path}: record already closed")
        self._file.write(self._packer.pack(entry))
        self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    @property
    def closed(self) -> bool:
        return self._file is None


class _Entries:
    """Every whole entry in order; stops quietly at a cut-short or corrupt tail.

    ``end`` is the offset just past the last whole entry (msgpack's own ``tell`` runs on to
    the end of the data once an unpack fails, so it cannot say where the good part ends).
    """

    def __init__(self, unpacker: msgpack.Unpacker):
        self.unpacker = unpacker
        self.end = 0

    def __iter__(self) -> Iterator[dict[str, Any]]:
        while True:
            try:
                entry = self.unpacker.unpack()
            except (msgpack.OutOfData, ValueError, msgpack.UnpackException):
                return
            self.end = self.unpacker.tell()
            if isinstance(entry, dict):
                yield entry


@dataclass
class Record:
    header: dict[str, Any]
    joins: list[dict[str, Any]] = field(default_factory=list)
    steps: list[dict[str, Any]] = field(default_factory=list)
    summary: dict[str, Any] | None = None
    events: dict[str, list[dict[str, Any]]] = field(default_factory=dict)   # other types
    truncated: bool = False     # the stream ended inside an entry

    @property
    def n_robots(self) -> int:
        return int(self.header["n_robots"])

    def positions(self) -> np.ndarray:
        """(T, n, dim) ground truth, one row per recorded step."""
        if not self.steps:
            return np.zeros((0, self.n_robots, int(self.header["dim"])))
        return np.array([s["positions"] for s in self.steps], dtype=float)

    def applied(self) -> np.ndarray:
        """(T, n) bool: whose command moved it in each step (step 0: nobody)."""
        return np.array([s["applied"] for s in self.steps], dtype=bool)

    def link_counts(self) -> np.ndarray:
        return np.array([len(s["links"]) for s in self.steps], dtype=int)


def read_header(path: str | Path) -> dict[str, Any]:
    """The record's header alone, without reading the rest (an hour of 300 robots is a GB)."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            header = next(iter(_Entries(msgpack.Unpacker(f, raw=False, strict_map_key=False))), None)
    except FileNotFoundError:
        raise RecordError(f"{path}: no such record file") from None
    return _checked_header(path, header)


def _checked_header(path: Path, header: dict | None) -> dict[str, Any]:
    """The first entry, if it is a header this reader knows; else RecordError in one line."""
    if not header or header.get("type") != "header" or header.get("format") != FORMAT:
        raise RecordError(f"{path}: not a quietswarm record (no header entry first)")
    if header.get("version") != VERSION:
        raise RecordError(f"{path}: record version {header.get('version')!r}, this reader knows {VERSION}")
    return header


def read_record(path: str | Path) -> Record:
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise RecordError(f"{path}: no such record file") from None
    unpacker = msgpack.Unpacker(raw=False, strict_map_key=False, max_buffer_size=max(len(data), 1))
    unpacker.feed(data)
    reader = _Entries(unpacker)
    entries = iter(reader)
    record = Record(header=_checked_header(path, next(entries, None)))
    for entry in entries:
        kind = entry.get("type")
        if kind == "step":
            record.steps.append(entry)
        elif kind == "join":
            record.joins.append(entry)
        elif kind == "summary":
            record.summary = entry
        elif isinstance(kind, str):
            record.events.setdefault(kind, []).append(entry)
    record.truncated = reader.end < len(data)
    return record

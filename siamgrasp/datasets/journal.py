"""A crash-safe, append-only journal of trials (images included, losslessly).

File format (text, one record per line):

    <sha256 hex of JSON> <JSON>\\n

The first line is a header {"format": "siamgrasp.trial-journal", "version": 1}; every other
line is one TrialRecord, its images as zlib-compressed raw array bytes (base64) with shape
and dtype, so they come back bit-exact. `append` returns only after the line is fsync'd (and,
when it created the file, after its directory is fsync'd too): a record whose `append`
returned survives a SIGKILL or a power cut. A kill in the middle of an append leaves a torn
last line (no newline): `records()` ignores it and the next `append` truncates it away. A bad
line anywhere else (or a torn header in a non-empty file) is corruption: DatasetError.
"""

import base64
import dataclasses
import hashlib
import json
import os
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from siamgrasp.datasets._fs import fsync_dir
from siamgrasp.datasets.records import SimTruth, TrialRecord
from siamgrasp.errors import DatasetError

HEADER = {"format": "siamgrasp.trial-journal", "version": 1}
_TAIL_PROBE = 1 << 16  # bytes read from the end at a time to find the last newline


def _encode_image(image: np.ndarray) -> dict[str, Any]:
    array = np.ascontiguousarray(image)
    return {
        "shape": list(array.shape),
        "dtype": array.dtype.str,
        "zlib": base64.b64encode(zlib.compress(array.tobytes(), 1)).decode("ascii"),
    }


def _decode_image(data: dict[str, Any]) -> np.ndarray:
    raw = zlib.decompress(base64.b64decode(data["zlib"]))
    return np.frombuffer(raw, dtype=np.dtype(data["dtype"])).reshape(data["shape"]).copy()


def _record_json(record: TrialRecord) -> dict[str, Any]:
    """Every field of the record (dataclasses.fields: no field is spelled out here)."""
    return {f.name: _json_value(getattr(record, f.name)) for f in dataclasses.fields(record)}


def _json_value(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return _encode_image(value)
    if isinstance(value, SimTruth):
        return {f.name: _json_value(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, tuple):
        return [float(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _record_from_json(data: dict[str, Any]) -> TrialRecord:
    fields = {}
    for f in dataclasses.fields(TrialRecord):
        value = data[f.name]
        if isinstance(value, dict) and "zlib" in value:
            value = _decode_image(value)
        elif f.name == "sim":
            value = None if value is None else SimTruth(**_tuples(value))
        elif isinstance(value, list):
            value = tuple(value)
        fields[f.name] = value
    return TrialRecord(**fields)


def _tuples(values: dict[str, Any]) -> dict[str, Any]:
    return {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}


def _line(payload: dict[str, Any]) -> bytes:
    body = json.dumps(payload, separators=(",", ":")).encode()
    return hashlib.sha256(body).hexdigest().encode() + b" " + body + b"\n"


def _parse(line: bytes, number: int, path: Path) -> dict[str, Any]:
    digest, _, body = line.partition(b" ")
    if hashlib.sha256(body).hexdigest().encode() != digest:
        raise DatasetError(f"corrupt record on line {number} of trial journal {path}")
    try:
        return json.loads(body)
    except json.JSONDecodeError as error:
        raise DatasetError(f"corrupt record on line {number} of trial journal {path}") from error


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        written = os.write(fd, view)
        view = view[written:]


class TrialJournal:
    """Append-only, fsync'd journal of TrialRecords at `path` (a file; parents made on need)."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    def __repr__(self) -> str:
        return f"TrialJournal({str(self.path)!r})"

    def exists(self) -> bool:
        return self.path.exists()

    def _create(self) -> None:
        """Header written and fsync'd, then the directory entry fsync'd."""
        missing = [p for p in (self.path.parent, *self.path.parent.parents) if not p.exists()]
        self.path.parent.mkdir(parents=True, exist_ok=True)
        for created in reversed(missing):  # make every new directory entry durable
            fsync_dir(created.parent)
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        try:
            _write_all(fd, _line(HEADER))
            os.fsync(fd)
        finally:
            os.close(fd)
        fsync_dir(self.path.parent)

    def _complete_length(self) -> int:
        """Bytes up to and including the last newline (0 when there is none)."""
        size = self.path.stat().st_size
        with self.path.open("rb") as f:
            end = size
            while end > 0:
                start = max(0, end - _TAIL_PROBE)
                f.seek(start)
                chunk = f.read(end - start)
                newline = chunk.rfind(b"\n")
                if newline >= 0:
                    return start + newline + 1
                end = start
        return 0

    def _drop_torn_tail(self) -> None:
        size = self.path.stat().st_size
        complete = self._complete_length()
        if complete == size:
            return
        if complete == 0:  # killed while writing the header: start the file afresh
            self.path.unlink()
            fsync_dir(self.path.parent)
            self._create()
            return
        with self.path.open("r+b") as f:
            f.truncate(complete)
            f.flush()
            os.fsync(f.fileno())

    def append(self, record: TrialRecord) -> None:
        """Append one record; returns only once it is on disk."""
        line = _line(_record_json(record))
        if self.path.exists():
            self._drop_torn_tail()
        else:
            self._create()
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
        try:
            _write_all(fd, line)
            os.fsync(fd)
        finally:
            os.close(fd)

    def records(self) -> list[TrialRecord]:
        """Every complete record, in append order ([] when the journal does not exist)."""
        if not self.path.exists():
            return []
        records = []
        with self.path.open("rb") as f:
            for number, line in enumerate(f, start=1):
                if not line.endswith(b"\n"):
                    break  # a torn last record (killed mid-append): ignored
                payload = _parse(line[:-1], number, self.path)
                if number == 1:
                    if payload != HEADER:
                        raise DatasetError(f"not a siamgrasp trial journal: {self.path}")
                    continue
                records.append(self._decode(payload, number))
        return records

    def _decode(self, payload: dict[str, Any], number: int) -> TrialRecord:
        try:
            return _record_from_json(payload)
        except (KeyError, TypeError, ValueError, zlib.error) as error:
            raise DatasetError(
                f"malformed record on line {number} of trial journal {self.path}"
            ) from error

    def __len__(self) -> int:
        return len(self.records())

    def clear(self) -> None:
        """Drop every record (atomically: a fresh header-only file replaces the journal)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(self.path.name + ".clearing")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            _write_all(fd, _line(HEADER))
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, self.path)
        fsync_dir(self.path.parent)

    def remove(self) -> None:
        """Delete the journal file (no error when it does not exist)."""
        try:
            self.path.unlink()
        except FileNotFoundError:
            return
        fsync_dir(self.path.parent)

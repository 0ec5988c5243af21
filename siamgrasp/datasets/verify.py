"""Checking versions against every digest stored with them (`siamgrasp verify`, `versions`).

A version's provenance.json holds, besides its content hash (of the decoded values), its own
record hash (an edited record), the files hash and each file's sha256 (a changed, missing or
added file). `folder_problems` compares a directory with such a record by bytes alone, naming
each file that differs and decoding nothing, so `pull` runs it on a downloaded revision before
anything reads the data. `version_problems` adds the content hash, recomputed from the values.
A problem is one short phrase ("data/chunk-000/file-000.parquet changed").
"""

import json
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from siamgrasp.datasets._fs import tree_files
from siamgrasp.datasets.hashing import content_hash, file_digest, files_hash
from siamgrasp.datasets.store import KIND_DIRS, PROVENANCE, record_hash
from siamgrasp.errors import DatasetError

_VERSION_DIR = re.compile(r"^v(\d{4,})$")  # as the store names version directories


class DigestCache:
    """File digests by (device, inode, size, mtime): a file hard-linked into many versions
    (every appended version shares its base's parquet files) is read once per check."""

    def __init__(self) -> None:
        self.digests: dict[tuple[int, int, int, int], str] = {}

    def digest(self, path: Path) -> str:
        st = path.stat()
        key = (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)
        if key not in self.digests:
            self.digests[key] = file_digest(path)
        return self.digests[key]


def read_record(folder: Path) -> dict[str, Any] | None:
    """The provenance record in `folder`, or None when it is missing or not a JSON object."""
    try:
        record = json.loads((folder / PROVENANCE).read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    return record if isinstance(record, dict) else None


def record_problems(record: dict[str, Any]) -> list[str]:
    """[f"{PROVENANCE} edited"] when the record no longer has the hash it was published with."""
    stored = record.get("record_hash")
    body = {k: v for k, v in record.items() if k != "record_hash"}
    if stored is not None and stored != record_hash(body):
        return [f"{PROVENANCE} edited"]
    return []


def folder_problems(
    folder: Path, record: dict[str, Any], cache: DigestCache | None = None
) -> list[str]:
    """Each file of `folder` that differs from the digests `record` holds, by bytes only."""
    problems = record_problems(record)
    digests = record.get("file_digests")
    if isinstance(digests, dict):
        return problems + _digest_problems(folder, digests, cache or DigestCache())
    expected = record.get("files_hash")
    if expected is not None and files_hash(folder) != expected:
        # A record without per-file digests cannot say which file it was.
        problems.append("its files (they no longer have the files hash; no per-file digests)")
    return problems


def _digest_problems(folder: Path, digests: dict[str, str], cache: DigestCache | None) -> list[str]:
    """Files missing, added or (with a cache to hash through) changed; `cache` None compares
    the file names alone, reading no bytes."""
    found = {
        p.relative_to(folder).as_posix(): p
        for p in tree_files(folder)
        if p.relative_to(folder).as_posix() != PROVENANCE
    }
    problems = []
    for rel in sorted(set(digests) | set(found)):
        if rel not in found:
            problems.append(f"{rel} missing")
        elif rel not in digests:
            problems.append(f"{rel} added")
        elif cache is not None and cache.digest(found[rel]) != digests[rel]:
            problems.append(f"{rel} changed")
    return problems


def listing_problems(folder: Path) -> list[str]:
    """What `versions` can tell without reading a data byte: an unreadable or edited record,
    a file missing or added. A changed byte takes `version_problems` (`siamgrasp verify`)."""
    record = read_record(folder)
    if record is None:
        return [f"{PROVENANCE} unreadable"]
    digests = record.get("file_digests")
    names = _digest_problems(folder, digests, None) if isinstance(digests, dict) else []
    return record_problems(record) + names


def version_problems(
    folder: Path, kind: str, cache: DigestCache | None = None, values: bool = True
) -> list[str]:
    """Everything stored with the version in `folder` that no longer holds: its record, each
    file's bytes and (`values`, datasets) the content hash of its decoded values."""
    record = read_record(folder)
    if record is None:
        return [f"{PROVENANCE} unreadable"]
    problems = folder_problems(folder, record, cache)
    if problems or not values or kind != "dataset":
        return problems  # a changed file decides it; nothing is decoded from changed bytes
    try:
        found = content_hash(folder)
    except DatasetError as error:
        return [f"its data does not open ({error})"]
    if found != record.get("content_hash"):
        return [f"its values hash to {found}, not the recorded {record.get('content_hash')}"]
    return []


@dataclass(frozen=True)
class Checked:
    """One version and what no longer holds of it (empty: as published)."""

    ref: str
    kind: str
    problems: list[str]

    @property
    def ok(self) -> bool:
        return not self.problems

    def line(self) -> str:
        if self.ok:
            return f"{self.ref} ({self.kind}): as published"
        return f"{self.ref} ({self.kind}) changed since it was published: " + ", ".join(
            self.problems
        )


@dataclass(frozen=True)
class Stored:
    """A version directory as it lies on disk (its record is not trusted to name it)."""

    kind: str
    name: str
    version: int
    path: Path

    @property
    def ref(self) -> str:
        return f"{self.name}@v{self.version}"


def stored_versions(root: Path) -> list[Stored]:
    """Every version directory under the run root `root`, sorted by name, version, kind."""
    found = []
    for kind, kind_dir in KIND_DIRS.items():
        base = Path(root) / kind_dir
        for name_dir in sorted(base.iterdir()) if base.is_dir() else []:
            for child in name_dir.iterdir() if name_dir.is_dir() else []:
                match = _VERSION_DIR.match(child.name)
                if match and child.is_dir():
                    found.append(Stored(kind, name_dir.name, int(match.group(1)), child))
    return sorted(found, key=lambda s: (s.name, s.version, s.kind))


def select(stored: list[Stored], refs: list[str], root: Path) -> list[Stored]:
    """The versions `refs` names (NAME@N or NAME@vN; a dataset's and a checkpoint's of one
    name both), or all of them when `refs` is empty."""
    chosen = []
    for ref in refs:
        wanted = _canonical_ref(ref)
        matches = [s for s in stored if s.ref == wanted]
        if not matches:
            raise DatasetError(f"no version {ref} in {root}")
        chosen.extend(m for m in matches if m not in chosen)
    return chosen if refs else stored


def check_versions(versions: Iterable[Stored], values: bool = True) -> Iterator[Checked]:
    """Each version checked against every digest stored with it, one after the other (a file
    shared by several is read once)."""
    cache = DigestCache()
    for v in versions:
        yield Checked(v.ref, v.kind, version_problems(v.path, v.kind, cache, values))


def _canonical_ref(ref: str) -> str:
    name, _, number = ref.strip().partition("@")
    number = number.removeprefix("v")
    if not name or not number.isdigit():
        raise DatasetError(f"bad version reference {ref!r} (expected NAME@N or NAME@vN)")
    return f"{name}@v{int(number)}"

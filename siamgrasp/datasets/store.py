"""A run directory of immutable, versioned artifacts in the Hugging Face hub layout.

    R/datasets/<name>/v0001/     a complete LeRobot v3 dataset + provenance.json
    R/checkpoints/<name>/v0001/  checkpoint files + provenance.json
    R/.staging/                  versions being built (never listed, never read)

Writing a version (crash-safe at every instant):

    with store.stage_dir("dataset", "trials") as tmp:   # an empty dir inside R
        write_trials(tmp, scenes, task=...)
        info = store.publish(tmp, "dataset", "trials", provenance)

`publish` hashes the content, writes provenance.json, marks every file read-only, fsyncs the
tree and renames it to the next free version number (one atomic rename; a concurrent
publisher simply gets the number after). `publish` may also be called after the `with`
block. An exception inside the block removes the staging directory, and a staging directory
left by a killed process is removed by the next `stage_dir` — a half-written version is never
visible. A version is never modified afterwards.
"""

import contextlib
import errno
import gc
import hashlib
import json
import os
import re
import shutil
import tempfile
import traceback
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from siamgrasp import __version__
from siamgrasp.datasets._fs import fsync_dir, fsync_tree, make_read_only, pid_alive
from siamgrasp.datasets.card import write_card
from siamgrasp.datasets.hashing import content_hash, digest_files, files_hash
from siamgrasp.datasets.layout import one_line
from siamgrasp.errors import DatasetError

Kind = Literal["dataset", "checkpoint"]
KIND_DIRS: dict[str, str] = {"dataset": "datasets", "checkpoint": "checkpoints"}
PROVENANCE = "provenance.json"
STAGING = ".staging"
PROVENANCE_FORMAT = "siamgrasp.provenance/1"
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_VERSION_DIR = re.compile(r"^v(\d{4,})$")
_TAKEN = (errno.EEXIST, errno.ENOTEMPTY)
_REF = re.compile(r"^(?P<name>[^@\s]+)(?:@v?(?P<version>\d+))?$")


@dataclass(frozen=True)
class VersionInfo:
    """One published version and its provenance record."""

    name: str
    version: int
    path: Path
    kind: str  # "dataset" or "checkpoint"
    stage: str  # the stage that made it
    inputs: list[dict] = field(hash=False)  # [{name, version, content_hash[, kind]}]
    content_hash: str  # "sha256:..." of the decoded values (datasets) or the files
    provenance_key: str  # identifies (stage, inputs, config, seed, package version)
    config: dict = field(hash=False)  # the resolved config of the stage
    seed: int | None
    package_version: str

    @property
    def ref(self) -> str:
        return f"{self.name}@v{self.version}"

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "version": self.version,
            "path": str(self.path),
            "kind": self.kind,
            "stage": self.stage,
            "inputs": self.inputs,
            "content_hash": self.content_hash,
            "provenance_key": self.provenance_key,
            "config": self.config,
            "seed": self.seed,
            "package_version": self.package_version,
        }


def _canonical(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)


def input_ref(value: "VersionInfo | dict") -> dict[str, Any]:
    """{name, version, content_hash} (plus kind when known) of an input version."""
    if isinstance(value, VersionInfo):
        return {"name": value.name, "version": value.version, "content_hash": value.content_hash}
    missing = [k for k in ("name", "version", "content_hash") if k not in value]
    if missing:
        raise DatasetError(f"input reference {value!r} lacks {missing}")
    return dict(value)


def provenance_record(
    stage: str, inputs: list, config: dict, seed: int | None, package_version: str = __version__
) -> dict[str, Any]:
    """What makes a version what it is: the stage, its inputs' refs, config, seed and package
    version (a published provenance.json holds these and the key they hash to)."""
    return {
        "stage": stage,
        "inputs": [input_ref(v) for v in inputs],
        "config": config,
        "seed": seed,
        "package_version": package_version,
    }


def provenance_key(
    stage: str, inputs: list, config: dict, seed: int | None, package_version: str = __version__
) -> str:
    """A default key: sha256 of the provenance record."""
    record = provenance_record(stage, inputs, config, seed, package_version)
    return hashlib.sha256(_canonical(record).encode()).hexdigest()


def record_hash(record: dict[str, Any]) -> str:
    """sha256 of a provenance record (without its own `record_hash`)."""
    return "sha256:" + hashlib.sha256(_canonical(record).encode()).hexdigest()


def _check_kind(kind: str) -> str:
    if kind not in KIND_DIRS:
        raise DatasetError(f"unknown artifact kind {kind!r} (expected 'dataset' or 'checkpoint')")
    return kind


def _check_name(name: str) -> str:
    if not _NAME.match(name):
        raise DatasetError(f"bad artifact name {name!r} (letters, digits, '_', '-', '.')")
    return name


def _release_writers(error: BaseException) -> None:
    """Collect what the failed build's frames still hold before its directory is removed.

    A writer that flushes when it is collected (LeRobot's episode-metadata parquet writer)
    would otherwise write into the staging directory after its removal, when the traceback
    is dropped, and leave it behind (seen on a full disk)."""
    seen: set[int] = set()
    current: BaseException | None = error
    while current is not None and id(current) not in seen:  # the chain it was raised in
        seen.add(id(current))
        traceback.clear_frames(current.__traceback__)
        current = current.__context__
    gc.collect()


# The run's log of evaluation and training events, one JSON object per line (R/metrics.jsonl).
METRICS_FILE = "metrics.jsonl"


class RunStore:
    """The versioned artifacts of one run directory `root` (created on first write)."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    def __repr__(self) -> str:
        return f"RunStore({str(self.root)!r})"

    # ---- reading -------------------------------------------------------------------------

    def _kind_dir(self, kind: str) -> Path:
        return self.root / KIND_DIRS[_check_kind(kind)]

    def _version_dirs(self, kind: str, name: str) -> list[tuple[int, Path]]:
        base = self._kind_dir(kind) / name
        if not base.is_dir():
            return []
        found = []
        for child in base.iterdir():
            match = _VERSION_DIR.match(child.name)
            if match and child.is_dir():
                found.append((int(match.group(1)), child))
        return sorted(found)

    def _load(self, kind: str, name: str, version: int, path: Path) -> VersionInfo:
        record_path = path / PROVENANCE
        try:
            record = json.loads(record_path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
            raise DatasetError(f"unreadable provenance {record_path}: {one_line(error)}") from error
        try:
            info = VersionInfo(
                name=record["name"],
                version=int(record["version"]),
                path=path,
                kind=record["kind"],
                stage=record["stage"],
                inputs=list(record["inputs"]),
                content_hash=record["content_hash"],
                provenance_key=record["provenance_key"],
                config=dict(record["config"]),
                seed=record["seed"],
                package_version=record["package_version"],
            )
        except (KeyError, TypeError, ValueError) as error:
            raise DatasetError(f"malformed provenance {record_path}: {one_line(error)}") from error
        if (info.name, info.version, info.kind) != (name, version, kind):
            raise DatasetError(f"provenance does not match its directory: {record_path}")
        return info

    def versions(self, name: str | None = None, kind: str | None = None) -> list[VersionInfo]:
        """Every published version (of `name` / `kind` when given), sorted by name, version."""
        kinds = [kind] if kind is not None else list(KIND_DIRS)
        found = []
        for k in kinds:
            kind_dir = self._kind_dir(k)
            names = (
                [name]
                if name is not None
                else (
                    sorted(p.name for p in kind_dir.iterdir() if p.is_dir())
                    if kind_dir.is_dir()
                    else []
                )
            )
            for n in names:
                found.extend(self._load(k, n, v, p) for v, p in self._version_dirs(k, n))
        return sorted(found, key=lambda i: (i.name, i.version, i.kind))

    def latest(self, name: str, kind: str = "dataset") -> VersionInfo | None:
        """The highest version of `name`, or None when there is none."""
        dirs = self._version_dirs(kind, _check_name(name))
        if not dirs:
            return None
        version, path = dirs[-1]
        return self._load(kind, name, version, path)

    def get(self, name: str, version: int, kind: str = "dataset") -> VersionInfo:
        path = self._kind_dir(kind) / _check_name(name) / f"v{version:04d}"
        if not path.is_dir():
            raise DatasetError(f"no version {version} of {kind} {name!r} in {self.root}")
        return self._load(kind, name, version, path)

    def resolve(self, ref: str, kind: str = "dataset") -> VersionInfo:
        """'trials' (latest), 'trials@3' or 'trials@v0003' -> VersionInfo (else DatasetError)."""
        match = _REF.match(ref.strip())
        if not match:
            raise DatasetError(f"bad version reference {ref!r} (expected NAME, NAME@N or NAME@vN)")
        name = _check_name(match.group("name"))
        if match.group("version") is None:
            latest = self.latest(name, kind)
            if latest is None:
                raise DatasetError(f"no {kind} {name!r} in {self.root}")
            return latest
        return self.get(name, int(match.group("version")), kind)

    def verify(self, info: VersionInfo) -> None:
        """DatasetError unless `info`'s files and provenance are as published.

        Checks the record's own hash (an edited provenance.json) and the files' bytes against
        the files hash recorded at publish (changed or corrupted data). Versions published
        before those were recorded are checked by their content hash instead (slower)."""
        record_path = info.path / PROVENANCE
        record = json.loads(record_path.read_text())
        stored = record.pop("record_hash", None)
        if stored is not None and stored != record_hash(record):
            raise DatasetError(f"{info.ref}: {record_path} was edited after it was published")
        expected = record.get("files_hash")
        if expected is not None:
            found = files_hash(info.path)
        else:
            expected = record["content_hash"]
            found = content_hash(info.path) if info.kind == "dataset" else files_hash(info.path)
        if found != expected:
            raise DatasetError(
                f"{info.ref}: its files changed after it was published ({info.path})"
            )

    def input_of(self, info: VersionInfo, name: str, kind: str = "dataset") -> VersionInfo | None:
        """The input version `name` that `info` was made from, or None when it has none."""
        for ref in info.inputs:
            if ref.get("name") == name:
                return self.get(name, int(ref["version"]), kind)
        return None

    def lineage(self, info: VersionInfo) -> Iterator[VersionInfo]:
        """`info`, then the version of its own name it was made from, and so on back (the
        trials a collect appended to or a score scored, the SN an update continued)."""
        seen = set()
        current: VersionInfo | None = info
        while current is not None and current.version not in seen:
            seen.add(current.version)
            yield current
            current = self.input_of(current, current.name, current.kind)

    def find(self, name: str, provenance_key: str, kind: str | None = None) -> VersionInfo | None:
        """The latest version of `name` made with this provenance key, if any (for reuse)."""
        matches = [v for v in self.versions(name, kind) if v.provenance_key == provenance_key]
        return matches[-1] if matches else None

    # ---- writing -------------------------------------------------------------------------

    def _remove_stale_staging(self, staging: Path) -> None:
        """Staging dirs of processes that no longer run are crash leftovers: remove them."""
        for child in staging.iterdir():
            parts = child.name.split("-")
            if len(parts) >= 3 and parts[-2].isdigit() and not pid_alive(int(parts[-2])):
                shutil.rmtree(child, ignore_errors=True)

    @contextlib.contextmanager
    def stage_dir(self, kind: str, name: str) -> Iterator[Path]:
        """An empty temporary directory inside R (same filesystem) to build a version in.

        Removed if the block raises; otherwise left for `publish` (inside or after the block).
        """
        _check_kind(kind)
        _check_name(name)
        staging = self.root / STAGING
        staging.mkdir(parents=True, exist_ok=True)
        self._remove_stale_staging(staging)
        tmp = Path(tempfile.mkdtemp(prefix=f"{kind}-{name}-{os.getpid()}-", dir=staging))
        try:
            yield tmp
        except BaseException as error:
            _release_writers(error)
            shutil.rmtree(tmp, ignore_errors=True)
            raise

    def _provenance_record(
        self, kind: str, name: str, provenance: dict[str, Any], content: str
    ) -> dict[str, Any]:
        if not isinstance(provenance.get("stage"), str):
            raise DatasetError(f"provenance of {name} needs a 'stage' string")
        inputs = [input_ref(v) for v in provenance.get("inputs", [])]
        config = provenance.get("config", {})
        seed = provenance.get("seed")
        package_version = provenance.get("package_version", __version__)
        key = provenance.get("provenance_key") or provenance_key(
            provenance["stage"], inputs, config, seed, package_version
        )
        extra = {
            k: v
            for k, v in provenance.items()
            if k not in ("stage", "inputs", "config", "seed", "package_version", "provenance_key")
        }
        record = {
            "format": PROVENANCE_FORMAT,
            "name": name,
            "kind": kind,
            "stage": provenance["stage"],
            "inputs": inputs,
            "config": json.loads(_canonical(config)),
            "seed": seed,
            "package_version": package_version,
            "provenance_key": key,
            "content_hash": content,
        }
        if extra:
            record["extra"] = json.loads(_canonical(extra))
        return record

    def publish(self, tmp: Path, kind: str, name: str, provenance: dict[str, Any]) -> VersionInfo:
        """Publish the staged directory `tmp` as the next version of `name` (atomic rename).

        `provenance`: {"stage": str, "inputs": [VersionInfo | {name, version, content_hash}],
        "config": dict, "seed": int | None} and optionally "package_version" and
        "provenance_key" (else computed by `provenance_key`). Datasets are validated and
        hashed by their decoded values; checkpoints by their files' bytes.
        """
        tmp = Path(tmp)
        _check_kind(kind)
        _check_name(name)
        if tmp.parent.resolve() != (self.root / STAGING).resolve() or not tmp.is_dir():
            raise DatasetError(f"{tmp} is not a staging directory of {self.root}")
        content = content_hash(tmp) if kind == "dataset" else files_hash(tmp)
        record = self._provenance_record(kind, name, provenance, content)
        if kind == "dataset":
            write_card(tmp, record)  # the Hub's README.md: not a value, not in the content hash
        # What `verify` checks on every read (the files hash), and what names a changed file.
        record["files_hash"], record["file_digests"] = digest_files(tmp)
        parent = self._kind_dir(kind) / name
        parent.mkdir(parents=True, exist_ok=True)
        existing = [v for v, _ in self._version_dirs_in(parent)]
        version = (max(existing) if existing else 0) + 1
        for _ in range(1000):
            target = parent / f"v{version:04d}"
            numbered = {**record, "version": version}
            self._write_provenance(tmp, {**numbered, "record_hash": record_hash(numbered)})
            if self._try_rename(tmp, target):
                fsync_dir(parent)
                return self._load(kind, name, version, target)
            version += 1  # taken by a concurrent publisher: the next number
        raise DatasetError(f"could not find a free version number under {parent}")

    @staticmethod
    def _write_provenance(tmp: Path, record: dict[str, Any]) -> None:
        """provenance.json (with the version number about to be taken), all durable."""
        path = tmp / PROVENANCE
        path.unlink(missing_ok=True)  # a new file (never a write through a hard link)
        path.write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
        make_read_only(tmp)
        fsync_tree(tmp)

    @staticmethod
    def _try_rename(tmp: Path, target: Path) -> bool:
        """Atomically rename `tmp` to `target`; False when `target` is taken."""
        if target.exists():  # rename() would silently replace an *empty* directory
            return False
        try:
            os.rename(tmp, target)
        except OSError as error:
            if isinstance(error, FileExistsError) or error.errno in _TAKEN:
                return False
            raise DatasetError(f"cannot publish {tmp}: {one_line(error)}") from error
        return True

    @staticmethod
    def _version_dirs_in(parent: Path) -> list[tuple[int, Path]]:
        found = []
        for child in parent.iterdir():
            match = _VERSION_DIR.match(child.name)
            if match:
                found.append((int(match.group(1)), child))
        return found

"""The stage runner: one function from named inputs to one new, immutable version.

A stage is identified by its provenance key: a hash of the stage name, its input versions
(with their content hashes), its resolved config, its seed and the package version. Running a
stage whose key already has a version reuses that version (unless `redo`), so re-running a
pipeline is cheap and deterministic. Outputs are built in a staging directory and published
atomically by the store; a failure leaves no version behind.

A stage whose input defaults to the latest version of its own output's name (collect appends
to the latest trials, score and rescore score them) would take its own earlier output for a
new input when it runs again. `earlier_run` finds that output in the latest version's lineage,
so that the command resolves its inputs as they were then and reuses its version.
"""

import dataclasses
import errno
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from siamgrasp.config_checks import as_recorded
from siamgrasp.datasets import RunStore, VersionInfo
from siamgrasp.datasets.layout import load_info, one_line
from siamgrasp.datasets.store import provenance_key, provenance_record
from siamgrasp.errors import DatasetError

_FULL = (errno.ENOSPC, errno.EDQUOT)  # a full disk, a full quota: the errors that name no path


@dataclass(frozen=True)
class StageResult:
    version: VersionInfo
    reused: bool  # True when an identical earlier run was found and nothing was recomputed
    seconds: float = 0.0  # wall time spent building it (for benchmarks; not in provenance)


def config_dict(config: Any) -> dict[str, Any]:
    """A JSON-ready view of a (nested) config dataclass, for provenance records."""
    return json.loads(json.dumps(as_recorded(config), default=str))


def settings_of[T](cls: type[T], options: T) -> T:
    """The `cls` part of a command's options. A stage's config holds only the stage's own
    settings; its command's options subclass it to add what the stage is handed beside it
    (the cell, the detector, the method), exactly once."""
    return cls(**{f.name: getattr(options, f.name) for f in dataclasses.fields(cls)})


def run_stage(
    store: RunStore,
    *,
    stage: str,
    kind: str,
    name: str,
    inputs: Sequence[VersionInfo],
    config: dict[str, Any],
    seed: int | None,
    build: Callable[[Path], None],
    redo: bool = False,
    log: Callable[[str], None] = print,
) -> StageResult:
    """Build `name` from `inputs` into a new version unless an identical run already exists.

    Every input is verified first (its files and provenance as published), so that nothing is
    built on, or reused for, a version changed after the fact."""
    for version in inputs:
        store.verify(version)
    key = provenance_key(stage, inputs, config, seed)
    existing = store.find(name, key)
    if existing is not None and not redo:
        log(
            f"{stage}: identical inputs, config and seed already made {name}@v{existing.version}; "
            "reusing it (pass --redo to rebuild)"
        )
        return StageResult(existing, reused=True)
    provenance = provenance_record(stage, inputs, config, seed) | {"provenance_key": key}
    started = time.perf_counter()
    version = _build_and_publish(store, kind, name, build, provenance)
    short_hash = version.content_hash.removeprefix("sha256:")[:12]
    log(f"{stage}: wrote {name}@v{version.version} ({short_hash})")
    return StageResult(version, reused=False, seconds=time.perf_counter() - started)


def _build_and_publish(
    store: RunStore, kind: str, name: str, build: Callable[[Path], None], provenance: dict
) -> VersionInfo:
    """`build` in a staging directory, published as the next version of `name`."""
    try:
        with store.stage_dir(kind, name) as tmp:
            build(tmp)
            return store.publish(tmp, kind, name, provenance)
    except OSError as error:
        if error.errno not in _FULL:
            raise
        raise DatasetError(
            f"{provenance['stage']}: no space left on the device of {store.root} while "
            f"building {name} ({one_line(error)}); nothing was published: free some and run "
            "the same command again"
        ) from error


def earlier_run(
    store: RunStore,
    latest: VersionInfo | None,
    made_by_this_call: Callable[[VersionInfo], bool],
    *,
    same_rows: bool = False,
) -> VersionInfo | None:
    """The newest version in `latest`'s lineage (`RunStore.lineage`) that this very call made,
    or None: then the call is a re-run of that version.

    `same_rows`: only while the versions from `latest` back to it hold the same rows, i.e.
    nothing was appended since (a stage that consumes new trials, such as score, has work to
    do once a collect added some; collect itself only appends, so anything after its own
    output is no new input to it)."""
    if latest is None:
        return None
    rows = frame_count(latest) if same_rows else None
    for version in store.lineage(latest):
        if rows is not None and frame_count(version) != rows:
            return None
        if made_by_this_call(version):
            return version
    return None


def frame_count(version: VersionInfo) -> int:
    """The rows (frames) of a dataset version, from its info.json."""
    return int(load_info(version.path)["total_frames"])

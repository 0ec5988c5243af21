"""The stage runner: one function from named inputs to one new, immutable version.

A stage is identified by its provenance key: a hash of the stage name, its input versions
(with their content hashes), its resolved config, its seed and the package version. Running a
stage whose key already has a version reuses that version (unless `redo`), so re-running a
pipeline is cheap and deterministic. Outputs are built in a staging directory and published
atomically by the store; a failure leaves no version behind.
"""

import dataclasses
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from siamgrasp.config_checks import as_recorded
from siamgrasp.datasets import RunStore, VersionInfo
from siamgrasp.datasets.store import provenance_key, provenance_record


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
    with store.stage_dir(kind, name) as tmp:
        build(tmp)
        version = store.publish(tmp, kind, name, provenance)
    short_hash = version.content_hash.removeprefix("sha256:")[:12]
    log(f"{stage}: wrote {name}@v{version.version} ({short_hash})")
    return StageResult(version, reused=False, seconds=time.perf_counter() - started)

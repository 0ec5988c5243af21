"""What `siamgrasp versions` lists: each version directory of a run root, with its record,
its size (rows and episodes of a dataset) and what its listing check found (an edited or
unreadable record, a file missing or added; verify.py). A version whose record cannot be read
is listed too, flagged, rather than stopping the listing."""

import contextlib
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from siamgrasp.datasets.layout import INFO_PATH
from siamgrasp.datasets.store import RunStore
from siamgrasp.datasets.verify import listing_problems, stored_versions
from siamgrasp.errors import DatasetError


def listed_versions(root: Path) -> Iterator[dict[str, Any]]:
    """One dict per version under `root`, sorted by name, version, kind: its record's fields
    (VersionInfo.to_json) when readable, "rows" and "episodes" (None for a checkpoint) and
    "problems" (empty: nothing seen changed)."""
    store = RunStore(root)
    for stored in stored_versions(root):
        row: dict[str, Any] = {
            "name": stored.name,
            "version": stored.version,
            "kind": stored.kind,
            "path": str(stored.path),
        }
        with contextlib.suppress(DatasetError):  # an unreadable or malformed record: flagged
            row |= store.get(stored.name, stored.version, stored.kind).to_json()
        row |= _size(stored.path, stored.kind)
        row["problems"] = listing_problems(stored.path) or _malformed(row)
        yield row


def _size(path: Path, kind: str) -> dict[str, int | None]:
    """A dataset's rows (frames: one per trial or pre-sample) and episodes, from info.json."""
    size: dict[str, int | None] = {"rows": None, "episodes": None}
    if kind == "dataset":
        try:
            info = json.loads((path / INFO_PATH).read_text())
            size = {"rows": int(info["total_frames"]), "episodes": int(info["total_episodes"])}
        except (OSError, ValueError, KeyError, TypeError):
            pass  # the listing check names the missing file; an edited one, verify
    return size


def _malformed(row: dict[str, Any]) -> list[str]:
    return [] if "content_hash" in row else ["provenance.json malformed"]

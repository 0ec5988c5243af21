"""Reading a written .rrd back with rerun's own reader: rows of one entity, in trial order."""

from pathlib import Path

from rerun.chunk import RrdReader


def entity_rows(path: Path, entity: str) -> list[dict]:
    """Every logged row of `entity` (e.g. "/scores/S") as a dict of its columns.

    Sorted by the `trial` timeline when the rows have it (then by other timelines).
    """
    rows = []
    for chunk in RrdReader(path).stream().to_chunks():
        if chunk.entity_path == entity:
            rows.extend(chunk.to_record_batch().to_pylist())
    keys = ("trial", "ssd_iteration", "sn_iteration")
    return sorted(rows, key=lambda r: tuple(r.get(k) or 0 for k in keys))


def entity_paths(path: Path) -> set[str]:
    return {chunk.entity_path for chunk in RrdReader(path).stream().to_chunks()}

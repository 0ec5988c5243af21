"""A new version with some scalar columns replaced, without re-encoding any image.

LeRobot keeps `image` features as PNG bytes inside the data parquet, so a new S column means
new data files. Each one is rewritten row group by row group (one row group per episode, as
LeRobot writes them) with the replaced columns swapped in: the image column chunks are copied
as bytes, never decoded. The per-episode stats of the replaced features in
`meta/episodes/**.parquet` and their entries in `meta/stats.json` are recomputed with
LeRobot's own stats functions; everything else (info.json, tasks.parquet) is hard-linked.
"""

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from siamgrasp.datasets._fs import link_or_copy, prepare_empty_dir, tree_files
from siamgrasp.datasets.layout import EPISODES_DIR, STATS_PATH, DatasetView, open_dataset
from siamgrasp.errors import DatasetError

_NOT_LEROBOT = ("provenance.json",)


def _rewrite_data_file(src: Path, dst: Path, values: dict[str, np.ndarray]) -> None:
    source = pq.ParquetFile(src)
    schema = source.schema_arrow
    dst.parent.mkdir(parents=True, exist_ok=True)
    writer = pq.ParquetWriter(dst, schema, compression="snappy", use_dictionary=True)
    try:
        for group in range(source.num_row_groups):
            table = source.read_row_group(group)
            rows = table.column("index").to_numpy()
            for key, column in values.items():
                position = schema.get_field_index(key)
                new = pa.array(column[rows], type=schema.field(key).type)
                table = table.set_column(position, schema.field(key), new)
            writer.write_table(table)
    finally:
        writer.close()


def _episode_stats(view: DatasetView, values: dict[str, np.ndarray]) -> list[dict]:
    """LeRobot's per-episode stats of the replaced features, episode by episode."""
    from lerobot.datasets.compute_stats import compute_episode_stats

    features = {key: view.features[key] for key in values}
    stats = []
    for start, stop in zip(
        view.episodes["dataset_from_index"], view.episodes["dataset_to_index"], strict=True
    ):
        episode = {key: column[start:stop] for key, column in values.items()}
        stats.append(compute_episode_stats(episode, features))
    return stats


def _rewrite_episodes_file(src: Path, dst: Path, stats: list[dict]) -> None:
    table = pq.read_table(src)
    episodes = table.column("episode_index").to_numpy()
    for key in stats[0]:
        for stat in stats[0][key]:
            name = f"stats/{key}/{stat}"
            if name not in table.column_names:
                raise DatasetError(f"episode stats lack {name} in {src}")
            field = table.schema.field(name)
            new = [np.asarray(stats[e][key][stat]).reshape(-1).tolist() for e in episodes]
            table = table.set_column(
                table.schema.get_field_index(name), field, pa.array(new, type=field.type)
            )
    dst.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, dst, compression="snappy", use_dictionary=True)


def _rewrite_stats_json(src: Path, dst: Path, stats: list[dict]) -> None:
    from lerobot.datasets.compute_stats import aggregate_stats
    from lerobot.datasets.io_utils import serialize_dict

    overall = json.loads(src.read_text())
    overall.update(serialize_dict(aggregate_stats(stats)))
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_text(json.dumps(overall, indent=4, ensure_ascii=False))


def rewrite_scores(view: DatasetView, out_dir: Path, values: dict[str, np.ndarray]) -> None:
    """Write `view` with `values` ({feature: (N,) array}) swapped in, to `out_dir`."""
    prepare_empty_dir(out_dir)
    out_dir.mkdir()
    data_files = {f.path for f in view.files}
    stats = _episode_stats(view, values)
    for src in tree_files(view.root):
        rel = src.relative_to(view.root).as_posix()
        dst = out_dir / rel
        if rel in _NOT_LEROBOT:
            continue
        if src in data_files:
            _rewrite_data_file(src, dst, values)
        elif rel.startswith(EPISODES_DIR + "/") and rel.endswith(".parquet"):
            _rewrite_episodes_file(src, dst, stats)
        elif rel == STATS_PATH:
            _rewrite_stats_json(src, dst, stats)
        else:
            link_or_copy(src, dst)
    open_dataset(out_dir)  # the result must read back

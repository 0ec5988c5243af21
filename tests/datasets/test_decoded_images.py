"""The process's decoded-image cache: equal bytes give the decode's pixels, bounded, read-only."""

from pathlib import Path

import cv2
import numpy as np
import pytest
from synthetic_trials import synthetic_scenes

from siamgrasp.datasets import content_hash, layout, read_side_images, read_top_images, write_trials
from siamgrasp.errors import DatasetError

SHAPE = (40, 56, 3)


def png(value: int, shape: tuple[int, int, int] = SHAPE) -> bytes:
    rng = np.random.default_rng(value)
    return cv2.imencode(".png", rng.integers(0, 256, shape, dtype=np.uint8))[1].tobytes()


def test_a_second_read_decodes_nothing_and_gives_the_same_pixels(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    root = tmp_path / "trials"
    write_trials(root, synthetic_scenes(7, [2, 3], shape=SHAPE), image_shape=SHAPE, task="t")
    monkeypatch.setattr(layout, "_DECODED", layout._DecodedImages(limit_bytes=2**24))
    decoded = []
    real_decode = layout._decode_checked
    monkeypatch.setattr(
        layout, "_decode_checked", lambda *a: decoded.append(a[4]) or real_decode(*a)
    )
    first = read_top_images(root), read_side_images(root)
    n_decoded = len(decoded)  # each distinct PNG once (blank side images of misses are equal)
    assert 0 < n_decoded <= 2 * len(first[0])
    again = read_top_images(root), read_side_images(root)
    hash_again = content_hash(root)  # hashing decodes every frame: all hits now
    assert len(decoded) == n_decoded
    for a, b in zip(first, again, strict=True):
        assert np.array_equal(a, b) and a is not b and a.flags.writeable
    # Uncached, the same bytes give the same pixels (and so the same content hash).
    monkeypatch.setattr(layout, "_DECODED", layout._DecodedImages(limit_bytes=0))
    assert content_hash(root) == hash_again
    assert np.array_equal(read_side_images(root), first[1])


def test_the_cache_is_bounded_oldest_out_and_read_only() -> None:
    blobs = [png(v) for v in range(4)]
    one = cv2.cvtColor(cv2.imdecode(np.frombuffer(blobs[0], np.uint8), 1), cv2.COLOR_BGR2RGB)
    cache = layout._DecodedImages(limit_bytes=3 * (one.nbytes + max(map(len, blobs))))
    for blob in blobs[:3]:
        cache.put(blob, layout._decode_checked(blob, "k", SHAPE, Path("x"), 0))
    assert cache.get(blobs[0]) is not None  # now the most recently used
    cache.put(blobs[3], layout._decode_checked(blobs[3], "k", SHAPE, Path("x"), 0))
    assert cache.get(blobs[1]) is None  # the least recently used went
    assert all(cache.get(b) is not None for b in (blobs[0], blobs[2], blobs[3]))
    assert cache.size <= cache.limit_bytes
    image = cache.get(blobs[0])
    assert np.array_equal(image, one) and not image.flags.writeable


def test_a_cached_image_is_still_checked_against_the_feature_shape(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(layout, "_DECODED", layout._DecodedImages(limit_bytes=2**24))
    blob = png(9)
    assert layout.decode_png(blob, "k", SHAPE, Path("d.parquet"), 0).shape == SHAPE
    for _ in range(2):  # the second time from the cache
        with pytest.raises(DatasetError, match=r"k image of shape \(40, 56, 3\), expected"):
            layout.decode_png(blob, "k", (30, 56, 3), Path("d.parquet"), 0)

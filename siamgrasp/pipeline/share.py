"""`siamgrasp push` / `pull`: dataset versions shared as Hub revisions.

A version is Hub-ready as it stands on disk (LeRobot v3 files, the dataset card README.md,
provenance.json). `push` uploads it as its own revision; `pull` brings one revision back into
a run root as a new version (stage "pull", naming its source), after checking that its
decoded values still have the content hash its provenance.json records.
"""

import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from siamgrasp.datasets import RunStore, VersionInfo, content_hash
from siamgrasp.datasets.remotes import (
    Remote,
    check_repo_id,
    check_revision,
    read_provenance,
    revision_of,
)
from siamgrasp.datasets.store import PROVENANCE
from siamgrasp.errors import DatasetError
from siamgrasp.pipeline.stage import run_stage

PULL_STAGE = "pull"


def push(
    store: RunStore,
    repo: str,
    versions: list[VersionInfo],
    remote: Remote,
    private: bool = False,
    log: Callable[[str], None] = print,
) -> list[str]:
    """Upload each version (verified first) as its own revision; returns the revisions."""
    check_repo_id(repo)
    names = {v.name for v in versions}
    if len(names) != 1 or any(v.kind != "dataset" for v in versions):
        raise DatasetError(f"a repo holds the versions of one dataset, got {sorted(names)}")
    done = set(remote.revisions(repo))
    pushed = []
    for version in versions:
        store.verify(version)
        revision = revision_of(version)
        if revision in done:  # the same version again, or another root's: never overwritten
            there = remote.provenance(repo, revision).get("content_hash")
            if there != version.content_hash:
                raise DatasetError(
                    f"{repo}@{revision} holds another {version.name} version ({there}); "
                    f"{version.ref} is {version.content_hash}: push it to another repo"
                )
            log(f"push: {repo}@{revision} holds {version.ref} already; skipped")
            continue
        message = f"{version.ref} ({version.content_hash}, stage {version.stage})"
        remote.upload(repo, revision, version.path, message, private)
        log(f"push: {version.ref} -> {repo}@{revision}")
        pushed.append(revision)
    return pushed


def pull(
    store: RunStore,
    repo: str,
    revision: str,
    remote: Remote,
    redo: bool = False,
    log: Callable[[str], None] = print,
) -> VersionInfo:
    """Bring one revision back as a new version of its dataset in `store`, its decoded values
    checked against the content hash its provenance.json records (DatasetError if not)."""
    check_repo_id(repo)
    check_revision(revision)
    with tempfile.TemporaryDirectory(prefix="siamgrasp-pull-") as tmp:
        pulled = Path(tmp) / "version"
        remote.download(repo, revision, pulled)
        source = _source_record(pulled, repo, revision)
        found = content_hash(pulled)
        if found != source["content_hash"]:
            raise DatasetError(
                f"{repo}@{revision}: its data hash {found} is not the {source['content_hash']} "
                "its provenance records (changed since it was published)"
            )

        def build(out_dir: Path) -> None:
            shutil.copytree(pulled, out_dir, dirs_exist_ok=True)
            (out_dir / PROVENANCE).unlink()  # the new version gets its own, naming its source

        config = {"repo": repo, "revision": revision, "source": source}
        result = run_stage(
            store,
            stage=PULL_STAGE,
            kind="dataset",
            name=source["name"],
            inputs=[],
            config=config,
            seed=None,
            build=build,
            redo=redo,
            log=log,
        )
    return result.version


def _source_record(path: Path, repo: str, revision: str) -> dict:
    """What the pulled revision's provenance says it is (name, version, stage, hash)."""
    record = read_provenance(path, repo, revision)
    try:
        source = {k: record[k] for k in ("name", "version", "stage", "content_hash")}
    except KeyError:
        raise DatasetError(f"{repo}@{revision}: its {PROVENANCE} lacks a field") from None
    if record.get("kind") != "dataset":
        raise DatasetError(f"{repo}@{revision} is not a dataset version")
    return source

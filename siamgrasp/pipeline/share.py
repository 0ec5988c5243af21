"""`siamgrasp push` / `pull`: dataset versions shared as Hub revisions LeRobot can open.

A version is Hub-ready as it stands on disk (LeRobot v3 files, the dataset card README.md,
provenance.json). `push` uploads each as its own tag `<name>-vNNNN` and moves `v3.0` to the
latest (datasets/revisions.py says why these names). `pull` brings one revision back into a
run root as a new version (stage "pull", naming its source), after checking its bytes
against the digests its provenance.json records (before anything is decoded), then its
decoded values against the content hash.
"""

import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from siamgrasp.datasets import RunStore, VersionInfo, content_hash
from siamgrasp.datasets._fs import tree_files
from siamgrasp.datasets.remotes import Remote, check_repo_id, check_revision, read_provenance
from siamgrasp.datasets.revisions import parse_revision, revision_name
from siamgrasp.datasets.store import PROVENANCE
from siamgrasp.datasets.verify import folder_problems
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
    """Upload each version (verified first) as its own revision, then point the latest tag
    at the highest version the repo holds; returns the revisions uploaded."""
    check_repo_id(repo)
    names = {v.name for v in versions}
    if len(names) != 1 or any(v.kind != "dataset" for v in versions):
        raise DatasetError(f"a repo holds the versions of one dataset, got {sorted(names)}")
    (name,) = names
    done = _repo_versions(repo, remote.revisions(repo), name)
    pushed = []
    for version in sorted(versions, key=lambda v: v.version):
        store.verify(version)
        revision = revision_name(version.name, version.version)
        if version.version in done:  # the same version again, or another root's: never changed
            _check_same(repo, revision, version, remote)
            log(f"push: {repo}@{revision} holds {version.ref} already; skipped")
            continue
        message = f"{version.ref} ({version.content_hash}, stage {version.stage})"
        remote.upload(repo, revision, version.path, message, private)
        log(f"push: {version.ref} -> {repo}@{revision}")
        pushed.append(revision)
        done[version.version] = revision
    # Every push ends here, so a push stopped before this line is finished by the next one.
    remote.mark_latest(repo, done[max(done)])
    return pushed


def _repo_versions(repo: str, revisions: list[str], name: str) -> dict[int, str]:
    """{version number: revision} of the repo's versions; all must be of dataset `name`."""
    found = {}
    for revision in revisions:
        other, number = parse_revision(revision)
        if other != name:
            raise DatasetError(f"{repo} holds {other} versions ({revision}), not {name}")
        found[number] = revision
    return found


def _check_same(repo: str, revision: str, version: VersionInfo, remote: Remote) -> None:
    there = remote.provenance(repo, revision).get("content_hash")
    if there != version.content_hash:
        raise DatasetError(
            f"{repo}@{revision} holds another {version.name} version ({there}); "
            f"{version.ref} is {version.content_hash}: push it to another repo"
        )


def pull(
    store: RunStore,
    repo: str,
    revision: str,
    remote: Remote,
    redo: bool = False,
    log: Callable[[str], None] = print,
) -> VersionInfo:
    """Bring one revision back as a new version of its dataset in `store`. Its bytes are
    checked against the digests its provenance.json records, then its decoded values
    against the content hash (DatasetError naming `repo@revision` if not)."""
    check_repo_id(repo)
    check_revision(revision)
    where = f"{repo}@{revision}"
    with tempfile.TemporaryDirectory(prefix="siamgrasp-pull-") as tmp:
        pulled = Path(tmp) / "version"
        remote.download(repo, revision, pulled)
        _drop_transport_files(pulled)
        source = _checked_source(pulled, where)

        def build(out_dir: Path) -> None:
            _copy_files(pulled, out_dir)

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


def _copy_files(pulled: Path, out_dir: Path) -> None:
    """The pulled files into `out_dir`, but its provenance.json (the new version gets its own,
    naming its source); an error names the file being written, not the temporary copy."""
    for source in tree_files(pulled):
        target = out_dir / source.relative_to(pulled)
        if target == out_dir / PROVENANCE:
            continue
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source, target)
        except OSError as error:  # a full disk, a read-only root
            raise OSError(error.errno, error.strerror, str(target)) from None


def _drop_transport_files(folder: Path) -> None:
    """What a transport adds beside a version's files: the Hub's .gitattributes, the
    .cache/ snapshot_download keeps in its local_dir. No version holds a dot entry."""
    for child in folder.iterdir():
        if child.name.startswith("."):
            shutil.rmtree(child) if child.is_dir() else child.unlink()


def _checked_source(pulled: Path, where: str) -> dict:
    """The pulled revision's provenance (name, version, stage, hash), once its bytes and
    then its decoded values are as published."""
    record = read_provenance(pulled, where)
    try:
        source = {k: record[k] for k in ("name", "version", "stage", "content_hash")}
    except KeyError:
        raise DatasetError(f"{where}: its {PROVENANCE} lacks a field") from None
    if record.get("kind") != "dataset":
        raise DatasetError(f"{where} is not a dataset version")
    problems = folder_problems(pulled, record)  # bytes only: nothing decoded yet
    if problems:
        raise DatasetError(f"{where} changed since it was published: {', '.join(problems)}")
    try:
        found = content_hash(pulled)
    except DatasetError as error:  # its message names our temporary copy, not the revision
        raise DatasetError(f"{where}: {str(error).replace(str(pulled), where)}") from None
    if found != source["content_hash"]:
        raise DatasetError(
            f"{where} changed since it was published: its values hash to {found}, not the "
            f"{source['content_hash']} its provenance records"
        )
    return source

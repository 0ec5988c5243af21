"""Where dataset versions are shared: one repo per dataset name, one tag per version.

A version's revision is the tag `<name>-vNNNN` and the tag `v3.0` follows the latest version
(revisions.py says why these names: they are what LeRobot resolves). A version appears
whole or not at all: its files are uploaded first and its tag created last, so an
interrupted push leaves no tag, and pushing again finishes it.

Two remotes implement the same operations: `HubRemote` (the Hugging Face Hub, through
`huggingface_hub`) and `DirectoryRemote` (a directory, e.g. a shared disk, laid out as
`DIR/<owner>/<name>/<revision>/`). `pipeline.share` pushes and pulls through either.
"""

import contextlib
import json
import logging
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Protocol

from siamgrasp.datasets._fs import pid_alive
from siamgrasp.datasets.revisions import LATEST, is_revision, parse_revision
from siamgrasp.datasets.store import PROVENANCE
from siamgrasp.errors import DatasetError

_REPO_ID = re.compile(r"^[A-Za-z0-9][\w.-]*/[A-Za-z0-9][\w.-]*$")
# The Hub branch a version's files are uploaded to before its tag exists: never a tag name,
# never a PEP 440 version (LeRobot ignores it).
UPLOAD_BRANCH = "upload-{revision}"


def check_repo_id(repo: str) -> str:
    if not _REPO_ID.match(repo):
        raise DatasetError(f"repo id must be OWNER/NAME (letters, digits, -_.), got {repo!r}")
    return repo


def check_revision(revision: str) -> str:
    """A version's tag (`trials-v0008`) or LATEST; DatasetError otherwise."""
    if revision != LATEST:
        parse_revision(revision)
    return revision


class Remote(Protocol):
    """Where versions are shared: one repo holds one dataset name, one tag per version."""

    def upload(
        self, repo: str, revision: str, folder: Path, message: str, private: bool
    ) -> None: ...

    def mark_latest(self, repo: str, revision: str) -> None: ...

    def download(self, repo: str, revision: str, into: Path) -> None: ...

    def revisions(self, repo: str) -> list[str]: ...

    def provenance(self, repo: str, revision: str) -> dict: ...


def read_provenance(folder: Path, where: str) -> dict:
    """The provenance.json of a revision's files in `folder`, as a dict (one-line error)."""
    try:
        record = json.loads((folder / PROVENANCE).read_text())
    except (OSError, ValueError):
        record = None
    if not isinstance(record, dict):
        raise DatasetError(f"{where} has no readable {PROVENANCE}")
    return record


class DirectoryRemote:
    """A directory standing in for the Hub: `root/<owner>/<name>/<revision>/` per version and
    a link `v3.0` to the latest. A revision is written to a hidden temporary name and renamed
    (one atomic step), never changed afterwards."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    def _repo_dir(self, repo: str) -> Path:
        return self.root / check_repo_id(repo)

    def _revision_dir(self, repo: str, revision: str) -> Path:
        return self._repo_dir(repo) / check_revision(revision)

    def upload(self, repo: str, revision: str, folder: Path, message: str, private: bool) -> None:
        target = self._revision_dir(repo, revision)
        if target.exists():
            raise DatasetError(f"{repo} already has revision {revision} ({target})")
        target.parent.mkdir(parents=True, exist_ok=True)
        _remove_dead_partials(target.parent, revision)
        partial = Path(tempfile.mkdtemp(prefix=f".{revision}-{os.getpid()}-", dir=target.parent))
        try:
            shutil.copytree(folder, partial, dirs_exist_ok=True)
            (partial / ".commit_message").write_text(message + "\n")
            partial.rename(target)
        except BaseException:
            shutil.rmtree(partial, ignore_errors=True)
            raise

    def mark_latest(self, repo: str, revision: str) -> None:
        link = self._repo_dir(repo) / LATEST
        if link.is_symlink() and os.readlink(link) == revision:
            return
        fresh = link.with_name(f".{LATEST}-{os.getpid()}")
        fresh.unlink(missing_ok=True)
        fresh.symlink_to(check_revision(revision))
        fresh.replace(link)  # atomic: the link names the old latest or the new one

    def download(self, repo: str, revision: str, into: Path) -> None:
        source = self._revision_dir(repo, revision)
        if not source.is_dir():
            raise DatasetError(f"{repo} has no revision {revision} under {self.root}")
        shutil.copytree(source, into, dirs_exist_ok=True, ignore=shutil.ignore_patterns(".*"))

    def revisions(self, repo: str) -> list[str]:
        parent = self._repo_dir(repo)
        if not parent.is_dir():
            return []
        return sorted(p.name for p in parent.iterdir() if is_revision(p.name) and p.is_dir())

    def provenance(self, repo: str, revision: str) -> dict:
        return read_provenance(self._revision_dir(repo, revision), f"{repo}@{revision}")


def _remove_dead_partials(parent: Path, revision: str) -> None:
    """Temporary copies of `revision` left by uploads whose process no longer runs."""
    for child in parent.glob(f".{revision}-*-*"):
        pid = child.name[len(revision) + 2 :].split("-")[0]
        if pid.isdigit() and not pid_alive(int(pid)):
            shutil.rmtree(child, ignore_errors=True)


class HubRemote:
    """The Hugging Face Hub: a dataset repo, one tag per version, `v3.0` on the latest.

    A version is uploaded to the branch `upload-<revision>` (which may take several commits),
    checked there, tagged, and the branch deleted. A push that stopped anywhere in between
    leaves that branch and no tag; the next push uploads what the branch lacks (the Hub
    skips files it holds already) and tags it."""

    def __init__(self) -> None:
        from huggingface_hub import HfApi

        self.api = HfApi()

    def _refs(self, repo: str) -> tuple[dict[str, str], dict[str, str]]:
        """({branch: commit}, {tag: commit}) of `repo`."""
        refs = self.api.list_repo_refs(repo, repo_type="dataset")
        branches = {b.name: b.target_commit for b in refs.branches}
        return branches, {t.name: t.target_commit for t in refs.tags}

    def upload(self, repo: str, revision: str, folder: Path, message: str, private: bool) -> None:
        branch = UPLOAD_BRANCH.format(revision=check_revision(revision))
        with _hub_errors(repo), _hub_quiet():
            self.api.create_repo(repo, repo_type="dataset", private=private, exist_ok=True)
            branches, tags = self._refs(repo)
            if revision not in tags:
                if branch not in branches:
                    self.api.create_branch(repo, branch=branch, repo_type="dataset", exist_ok=True)
                commit = self.api.upload_folder(
                    repo_id=repo,
                    repo_type="dataset",
                    folder_path=str(folder),
                    revision=branch,
                    commit_message=message,
                    delete_patterns="*",  # the branch holds this version's files, no others
                )
                self._check_landed(repo, revision, commit.oid, folder)
                self.api.create_tag(
                    repo,
                    tag=revision,
                    revision=commit.oid,
                    tag_message=message,
                    repo_type="dataset",
                )
            if branch in branches or revision not in tags:
                self.api.delete_branch(repo, branch=branch, repo_type="dataset")

    def _check_landed(self, repo: str, revision: str, commit: str, folder: Path) -> None:
        """The uploaded commit must hold this version's provenance before it is tagged."""
        sent = read_provenance(folder, str(folder))
        if self.provenance(repo, commit) != sent:
            raise DatasetError(f"{repo}: the upload of {revision} does not hold its {PROVENANCE}")

    def mark_latest(self, repo: str, revision: str) -> None:
        with _hub_errors(repo), _hub_quiet():
            _, tags = self._refs(repo)
            if revision not in tags:
                raise DatasetError(f"{repo} has no revision {revision}")
            if tags.get(LATEST) == tags[revision]:
                return
            if LATEST in tags:  # a tag cannot be moved: deleted and made again
                self.api.delete_tag(repo, tag=LATEST, repo_type="dataset")
            self.api.create_tag(
                repo,
                tag=LATEST,
                revision=tags[revision],
                tag_message=f"the latest version: {revision}",
                repo_type="dataset",
            )

    def download(self, repo: str, revision: str, into: Path) -> None:
        from huggingface_hub import snapshot_download

        with _hub_errors(repo, revision), _hub_quiet():
            snapshot_download(repo, repo_type="dataset", revision=revision, local_dir=str(into))

    def revisions(self, repo: str) -> list[str]:
        from huggingface_hub.errors import RepositoryNotFoundError

        with _hub_errors(repo):
            try:
                _, tags = self._refs(repo)
            except RepositoryNotFoundError:
                return []  # a first push creates the repo
        return sorted(name for name in tags if is_revision(name))

    def provenance(self, repo: str, revision: str) -> dict:
        from huggingface_hub import hf_hub_download

        with _hub_errors(repo, revision), _hub_quiet():
            path = hf_hub_download(repo, PROVENANCE, repo_type="dataset", revision=revision)
        return read_provenance(Path(path).parent, f"{repo}@{revision}")


@contextlib.contextmanager
def _hub_errors(repo: str, revision: str | None = None) -> Iterator[None]:
    """The Hub's errors (offline, unknown repo or revision, HTTP) as one line."""
    import httpx
    from huggingface_hub.errors import RemoteEntryNotFoundError, RevisionNotFoundError

    try:
        yield
    except (RevisionNotFoundError, RemoteEntryNotFoundError) as error:
        what = f"no revision {revision}" if revision else "no such revision"
        raise DatasetError(f"the Hub, {repo}: {what}") from error
    except (OSError, httpx.HTTPError) as error:  # every huggingface_hub network error
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise DatasetError(f"the Hub, {repo}: {first}") from error


@contextlib.contextmanager
def _hub_quiet() -> Iterator[None]:
    """No progress bars and no notices ("No files have been modified...") from
    huggingface_hub while it works for us; its errors still reach the user, as one line."""
    from huggingface_hub.utils import (
        are_progress_bars_disabled,
        disable_progress_bars,
        enable_progress_bars,
    )

    logger = logging.getLogger("huggingface_hub")
    level, bars_were_off = logger.level, are_progress_bars_disabled()
    disable_progress_bars()
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)
        if not bars_were_off:
            enable_progress_bars()

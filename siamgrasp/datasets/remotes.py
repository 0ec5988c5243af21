"""Where dataset versions are shared: one repo per dataset name, one revision per version.

A version's revision is `vNNNN` (a Hub branch named after its version number), so versions
never overwrite each other the way one re-tagged `v3.0` would. Two remotes implement the
same three operations: `HubRemote` (the Hugging Face Hub, through `huggingface_hub`) and
`DirectoryRemote` (a directory, e.g. a shared disk, laid out as `DIR/<owner>/<name>/<rev>/`).
`pipeline.share` pushes and pulls through either.
"""

import contextlib
import json
import re
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Protocol

from siamgrasp.datasets.store import PROVENANCE, VersionInfo
from siamgrasp.errors import DatasetError

_REPO_ID = re.compile(r"^[A-Za-z0-9][\w.-]*/[A-Za-z0-9][\w.-]*$")
_REVISION = re.compile(r"^v\d{4,}$")


def revision_of(version: VersionInfo) -> str:
    """The Hub revision of a version: `v` and its four-digit number (`trials@8` -> `v0008`)."""
    return f"v{version.version:04d}"


def check_repo_id(repo: str) -> str:
    if not _REPO_ID.match(repo):
        raise DatasetError(f"repo id must be OWNER/NAME (letters, digits, -_.), got {repo!r}")
    return repo


def check_revision(revision: str) -> str:
    if not _REVISION.match(revision):
        raise DatasetError(f"revision must be vNNNN (a version's number), got {revision!r}")
    return revision


class Remote(Protocol):
    """Where versions are shared: one repo holds one dataset name, one revision per version."""

    def upload(
        self, repo: str, revision: str, folder: Path, message: str, private: bool
    ) -> None: ...

    def download(self, repo: str, revision: str, into: Path) -> None: ...

    def revisions(self, repo: str) -> list[str]: ...

    def provenance(self, repo: str, revision: str) -> dict: ...


class DirectoryRemote:
    """A directory standing in for the Hub: `root/<owner>/<name>/<revision>/` per version.
    A revision is written once (to a temporary name, then renamed), never changed."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    def _revision_dir(self, repo: str, revision: str) -> Path:
        return self.root / check_repo_id(repo) / check_revision(revision)

    def upload(self, repo: str, revision: str, folder: Path, message: str, private: bool) -> None:
        target = self._revision_dir(repo, revision)
        if target.exists():
            raise DatasetError(f"{repo} already has revision {revision} ({target})")
        target.parent.mkdir(parents=True, exist_ok=True)
        partial = Path(tempfile.mkdtemp(prefix=f".{revision}-", dir=target.parent))
        try:
            shutil.copytree(folder, partial, dirs_exist_ok=True)
            (partial / ".commit_message").write_text(message + "\n")
            partial.rename(target)
        except BaseException:
            shutil.rmtree(partial, ignore_errors=True)
            raise

    def download(self, repo: str, revision: str, into: Path) -> None:
        source = self._revision_dir(repo, revision)
        if not source.is_dir():
            raise DatasetError(f"{repo} has no revision {revision} under {self.root}")
        shutil.copytree(source, into, dirs_exist_ok=True, ignore=shutil.ignore_patterns(".*"))

    def revisions(self, repo: str) -> list[str]:
        parent = self.root / check_repo_id(repo)
        if not parent.is_dir():
            return []
        return sorted(p.name for p in parent.iterdir() if _REVISION.match(p.name))

    def provenance(self, repo: str, revision: str) -> dict:
        return read_provenance(self._revision_dir(repo, revision), repo, revision)


class HubRemote:
    """The Hugging Face Hub: a dataset repo, one branch `vNNNN` per version."""

    def __init__(self) -> None:
        from huggingface_hub import HfApi

        self.api = HfApi()

    def upload(self, repo: str, revision: str, folder: Path, message: str, private: bool) -> None:
        with _hub_errors(repo):
            self.api.create_repo(repo, repo_type="dataset", private=private, exist_ok=True)
            self.api.create_branch(repo, branch=revision, repo_type="dataset", exist_ok=True)
            self.api.upload_folder(
                repo_id=repo,
                repo_type="dataset",
                folder_path=str(folder),
                revision=revision,
                commit_message=message,
            )

    def download(self, repo: str, revision: str, into: Path) -> None:
        from huggingface_hub import snapshot_download

        with _hub_errors(repo):
            snapshot_download(repo, repo_type="dataset", revision=revision, local_dir=str(into))

    def revisions(self, repo: str) -> list[str]:
        from huggingface_hub.errors import RepositoryNotFoundError

        with _hub_errors(repo):
            try:
                refs = self.api.list_repo_refs(repo, repo_type="dataset")
            except RepositoryNotFoundError:
                return []  # a first push creates the repo
        return sorted(b.name for b in refs.branches if _REVISION.match(b.name))

    def provenance(self, repo: str, revision: str) -> dict:
        from huggingface_hub import hf_hub_download

        with _hub_errors(repo):
            path = hf_hub_download(repo, PROVENANCE, repo_type="dataset", revision=revision)
        return read_provenance(Path(path).parent, repo, revision)


def read_provenance(folder: Path, repo: str, revision: str) -> dict:
    """The provenance.json of a revision's files in `folder`, as a dict (one-line error)."""
    try:
        record = json.loads((folder / PROVENANCE).read_text())
    except (OSError, ValueError):
        record = None
    if not isinstance(record, dict):
        raise DatasetError(f"{repo}@{revision} has no readable {PROVENANCE}")
    return record


@contextlib.contextmanager
def _hub_errors(repo: str) -> Iterator[None]:
    """The Hub's errors (offline, unknown repo or revision, HTTP) as one line."""
    try:
        yield
    except OSError as error:  # every huggingface_hub network error is one
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise DatasetError(f"the Hub, {repo}: {first}") from error

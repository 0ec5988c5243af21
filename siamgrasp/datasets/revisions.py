"""The names of a dataset's versions on the Hub, chosen for how LeRobot 0.6.1 reads revisions.

`LeRobotDataset(repo_id, revision=R)` treats R as a *codebase version* whenever it parses as
a PEP 440 version (`packaging.version.parse`): it then lists the repo's branches and tags,
keeps those that parse as versions too, and asks for `f"v{best}"`. So `v0008` becomes "v8"
(a ref that does not exist), and with no revision at all (R = "v3.0") refs named v0001..vN
read as versions 1..N, whose major is below 3: its backward-compatibility error. A name that
does not parse is used as it is.

So each version is the tag `<name>-vNNNN` (`trials-v0008`: never a PEP 440 version), and the
tag LATEST (`v3.0`, the codebase version LeRobot asks for by default) is moved to the highest
version, so `LeRobotDataset(repo_id)` opens the latest and `revision="trials-v0008"` one.
"""

import re

import packaging.version

from siamgrasp.datasets.layout import CODEBASE_VERSION
from siamgrasp.errors import DatasetError

LATEST = CODEBASE_VERSION  # the tag LeRobot resolves when no revision is given
_REVISION = re.compile(r"^(?P<name>[A-Za-z0-9][A-Za-z0-9_.-]*)-v(?P<version>\d{4,})$")


def is_lerobot_version(revision: str) -> bool:
    """Whether LeRobot would read `revision` as a codebase version rather than a ref name."""
    try:
        packaging.version.parse(revision)
    except packaging.version.InvalidVersion:
        return False
    return True


def revision_name(name: str, version: int) -> str:
    """The Hub tag of version `version` of dataset `name`: `trials`, 8 -> `trials-v0008`."""
    revision = f"{name}-v{version:04d}"
    if not _REVISION.match(revision) or is_lerobot_version(revision):
        raise DatasetError(f"dataset name {name!r} gives no usable Hub revision ({revision})")
    return revision


def parse_revision(revision: str) -> tuple[str, int]:
    """`trials-v0008` -> ("trials", 8); DatasetError for anything else."""
    match = _REVISION.match(revision)
    if not match:
        raise DatasetError(
            f"revision must be NAME-vNNNN (a version's tag, e.g. trials-v0008), got {revision!r}"
        )
    return match.group("name"), int(match.group("version"))


def is_revision(revision: str) -> bool:
    return _REVISION.match(revision) is not None

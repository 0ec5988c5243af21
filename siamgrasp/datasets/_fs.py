"""Filesystem helpers for immutable versions: fsync, read-only trees, hard links that never alias.

A version directory is published by a rename, so everything in it must be on disk first
(`fsync_tree`). Files shared between versions are hard links; code that builds a new version
never opens a linked file for writing: changed files are always written fresh (new inode).
"""

import os
import shutil
import stat
from pathlib import Path

READ_ONLY_FILE = 0o444


def fsync_file(path: Path) -> None:
    """Flush one file's data and metadata to disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_dir(path: Path) -> None:
    """Flush a directory's entries (a create, rename or unlink inside it) to disk."""
    fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def tree_files(root: Path) -> list[Path]:
    """Every regular file under `root`, sorted by path (relative order is stable)."""
    return sorted(p for p in root.rglob("*") if p.is_file() and not p.is_symlink())


def fsync_tree(root: Path) -> None:
    """fsync every file, then every directory (deepest first), under and including `root`."""
    for path in tree_files(root):
        fsync_file(path)
    dirs = sorted((p for p in root.rglob("*") if p.is_dir()), key=lambda p: -len(p.parts))
    for path in [*dirs, root]:
        fsync_dir(path)


def make_read_only(root: Path) -> None:
    """Mark every file under `root` read-only (directories stay removable with `rm -r`)."""
    for path in tree_files(root):
        path.chmod(READ_ONLY_FILE)


def is_read_only(path: Path) -> bool:
    return not path.stat().st_mode & (stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH)


def link_or_copy(src: Path, dst: Path) -> bool:
    """Hard-link `src` to `dst` (sharing its bytes); copy when linking is impossible.

    Returns True when linked. The caller must never open `dst` for writing afterwards.
    """
    dst.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(src, dst)
        return True
    except OSError:  # another filesystem, or links not supported: a copy is equivalent
        shutil.copyfile(src, dst)
        return False


def copy_fresh(src: Path, dst: Path) -> None:
    """Copy `src` to a new, writable file `dst` (never a link: `dst` will be rewritten)."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, dst)


def prepare_empty_dir(path: Path) -> None:
    """Make sure `path` does not exist (an existing *empty* directory is removed).

    LeRobot's `create` insists on making the dataset root itself; staging directories are
    created empty, so they are accepted here.
    """
    if path.is_dir() and not any(path.iterdir()):
        path.rmdir()
    elif path.exists():
        from siamgrasp.errors import DatasetError

        raise DatasetError(f"output directory {path} already exists and is not empty")
    path.parent.mkdir(parents=True, exist_ok=True)


def pid_alive(pid: int) -> bool:
    """Whether process `pid` still runs (a staging folder named by it is then not abandoned)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it runs, as another user
        return True
    return True

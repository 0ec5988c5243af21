"""The project states facts, not how they were found: no tracked file (code, comments, tests,
benchmarks, results, README, docs) and no tracked path names a working period of its makers
or a numbered entry of their tracker. The scanner is tested on planted words first.

The patterns are built from parts, so that this file does not hold what it looks for.
"""

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_PERIOD = "sess" + "ion"
_ENTRY = "iss" + "ue"
# Letters, not word characters, bound the words: a file name glues them to _ and digits.
WORD = re.compile(rf"(?<![a-z]){_PERIOD}s?(?![a-z])", re.IGNORECASE)
TRACKER_REF = re.compile(
    rf"(?<![a-z]){_ENTRY}s?[\s_-]*#?\d+"  # the word, then a number (spaced, _, -, # or glued)
    r"|(?<![\w&#/])#\d+\b",  # a bare #N (not an HTML entity, not a URL fragment)
    re.IGNORECASE,
)
PATTERNS = (WORD, TRACKER_REF)
SNIFF_BYTES = 8192  # a NUL byte in the first 8 KiB marks a binary file, as git decides


def tracked_files(root: Path) -> list[str]:
    """The paths git tracks under `root` (relative, '/'-separated)."""
    listing = subprocess.run(
        ["git", "-C", str(root), "ls-files", "-z"], capture_output=True, check=True
    ).stdout
    return [name for name in listing.decode("utf-8").split("\0") if name]


def text_of(path: Path) -> str | None:
    """The file's text; None for a binary file (a NUL byte, or not UTF-8) or one that is gone
    from the working tree."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return None
    if b"\0" in data[:SNIFF_BYTES]:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def offences(name: str, text: str | None) -> list[str]:
    """`name:line: match` for each offending word in the path and in its text (line 0 is the
    path itself)."""
    found = [f"{name}:0: {m.group(0)}" for rx in PATTERNS for m in rx.finditer(name)]
    for number, line in enumerate((text or "").splitlines(), start=1):
        found += [f"{name}:{number}: {m.group(0)}" for rx in PATTERNS for m in rx.finditer(line)]
    return found


def scan(root: Path) -> list[str]:
    """Every offence in the tracked files of the repository at `root`."""
    return [hit for name in tracked_files(root) for hit in offences(name, text_of(root / name))]


needs_git = pytest.mark.skipif(
    shutil.which("git") is None or not (ROOT / ".git").exists(), reason="not a git checkout"
)


@needs_git
def test_no_tracked_file_or_path_names_a_period_or_a_tracker_entry():
    found = scan(ROOT)
    assert not found, f"{len(found)} found, e.g.:\n" + "\n".join(found[:40])


def test_the_patterns_find_what_they_are_for():
    planted = [
        f"made in {_PERIOD} 25",
        f"two {_PERIOD.upper()}S later",
        f"see {_ENTRY} 10",
        f"{_ENTRY.capitalize()}s 16, 10 measured it",
        f"the {_ENTRY}-5 target",
        f"benchmarks/{_ENTRY}10_queue.py",
        f"as asked in #{12}.",
    ]
    clean = [
        "the SSD's loss (Eq. 1-2)",
        f"a {_PERIOD}less word, a pos{_PERIOD}",
        f"an {_ENTRY} with the pads, a t{_ENTRY} 3 cm thick",
        "&#10; in XML, colour #1f77b4, docs/page#3",
    ]
    assert all(any(rx.search(s) for rx in PATTERNS) for s in planted)
    assert not [s for s in clean if any(rx.search(s) for rx in PATTERNS)]


def test_offences_name_the_file_and_line_and_skip_binary_files(tmp_path):
    text = tmp_path / "notes.md"
    text.write_text(f"fine\nthe {_PERIOD} before\n")
    binary = tmp_path / "figure.png"
    binary.write_bytes(b"\x89PNG\0\0" + _PERIOD.encode())
    assert offences("notes.md", text_of(text)) == [f"notes.md:2: {_PERIOD}"]
    assert text_of(binary) is None
    name = f"results/d1_stopped_{_PERIOD}25/settings.json"
    assert offences(name, None) == [f"{name}:0: {_PERIOD}"]


@needs_git
def test_the_scan_fails_on_a_word_planted_in_a_tracked_file(tmp_path):
    subprocess.run(["git", "init", "-q", str(tmp_path)], check=True)
    (tmp_path / "clean.py").write_text("x = 1  # the optimum\n")
    (tmp_path / "planted.py").write_text(f"x = 1\n# as in {_ENTRY} 44\n")
    (tmp_path / "untracked.md").write_text(f"the {_PERIOD}\n")  # git does not track it
    subprocess.run(["git", "-C", str(tmp_path), "add", "clean.py", "planted.py"], check=True)
    assert scan(tmp_path) == [f"planted.py:2: {_ENTRY} 44"]

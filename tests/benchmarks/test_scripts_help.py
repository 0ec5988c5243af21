"""Every script of benchmarks/ and benchmarks/investigations/ starts and answers --help (its
imports resolve, by the package's names, and it parses its options before any work), and
every other module of the package imports.

One fresh interpreter answers for all of them, each script run as `python -m NAME --help`
runs it (`runpy`, as `__main__`, sys.argv[0] its file): torch, MuJoCo and LeRobot are then
imported once, not once per script (7 CPU-seconds in all instead of 90, on 2 cores)."""

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / "benchmarks"
MODULES = sorted(p for p in PACKAGE.rglob("*.py") if "results" not in p.relative_to(PACKAGE).parts)
SCRIPTS = [p for p in MODULES if 'if __name__ == "__main__":' in p.read_text()]
LIBRARIES = [p for p in MODULES if p not in SCRIPTS]
TIMEOUT_S = 600  # the imports take seconds; far more on shared, loaded cores
# Prints one JSON line per module as it answers, so a script that hangs is named.
RUNNER = """
import contextlib, importlib, io, json, runpy, sys, traceback, warnings
warnings.simplefilter("ignore", RuntimeWarning)  # runpy: a script another one imported
for kind, name in (arg.split(":") for arg in sys.argv[1:]):
    answer, out = {"name": name, "exit": None, "error": None}, io.StringIO()
    try:
        with contextlib.redirect_stdout(out):
            if kind == "script":
                sys.argv = [None, "--help"]
                runpy.run_module(name, run_name="__main__", alter_sys=True)
            else:
                importlib.import_module(name)
    except SystemExit as done:
        answer["exit"] = done.code
    except BaseException:
        answer["error"] = traceback.format_exc()[-3000:]
    answer["stdout"] = out.getvalue()[:300]
    print(json.dumps(answer), flush=True)
"""


def module_name(path: Path) -> str:
    parts = path.relative_to(REPO).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


@pytest.fixture(scope="module")
def answers() -> dict[str, dict]:
    args = [f"script:{module_name(p)}" for p in SCRIPTS]
    args += [f"library:{module_name(p)}" for p in LIBRARIES]
    command = [sys.executable, "-c", RUNNER, *args]
    try:
        done = subprocess.run(command, cwd=REPO, capture_output=True, text=True, timeout=TIMEOUT_S)
        stdout = done.stdout
    except subprocess.TimeoutExpired as expired:  # the answers so far; the rest fail below
        stdout = (expired.stdout or b"").decode()
    lines = (json.loads(line) for line in stdout.splitlines() if line.startswith("{"))
    return {answer["name"]: answer for answer in lines}


@pytest.mark.parametrize("script", SCRIPTS, ids=module_name)
def test_script_answers_help(answers: dict, script: Path) -> None:
    answer = answers.get(module_name(script))
    assert answer is not None, f"no answer in {TIMEOUT_S} s: work before argparse?"
    assert answer["error"] is None, answer["error"]
    assert answer["exit"] == 0, answer
    assert answer["stdout"].startswith(f"usage: {script.name} "), answer["stdout"]


@pytest.mark.parametrize("library", LIBRARIES, ids=module_name)
def test_library_imports(answers: dict, library: Path) -> None:
    answer = answers.get(module_name(library))
    assert answer is not None, f"no answer in {TIMEOUT_S} s"
    assert answer["error"] is None, answer["error"]
    assert answer["exit"] is None, answer  # importing it runs nothing


def test_the_runner_reports_a_broken_script(tmp_path: Path) -> None:
    """The check can fail: a script whose import fails, and one without --help, are told."""
    package = tmp_path / "broken"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "bad_import.py").write_text("import no_such_module_here\n")
    (package / "no_parser.py").write_text("print('work before any parser')\n")
    command = [sys.executable, "-c", RUNNER, "script:broken.bad_import", "script:broken.no_parser"]
    done = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=60)
    bad, plain = (json.loads(line) for line in done.stdout.splitlines())
    assert "ModuleNotFoundError" in bad["error"]
    assert (plain["error"], plain["exit"]) == (None, None)  # exit 0 is what a script must give
    assert plain["stdout"] == "work before any parser\n"


def test_modules_import_each_other_by_the_package_name() -> None:
    """`from benchmarks.common import ...`, never `from common import ...`: a bare name only
    resolves when the script's own folder happens to be on sys.path."""
    bare = {p.stem for p in MODULES} - {"__init__"}
    assert len(SCRIPTS) > 10  # the glob found the package
    for path in MODULES:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module]
            else:
                continue
            for name in names:
                assert name.split(".")[0] not in bare, f"{path.relative_to(REPO)}: {name}"

"""docs/results.md from benchmarks/results/: every Table II with its command, commit and machine.

    .venv/bin/python -m benchmarks.results_doc           # writes docs/results.md
    .venv/bin/python -m benchmarks.results_doc --check   # exit 1 if docs/results.md is stale

A Table II folder is any folder under the results holding `table2.md`; its `settings.json`
(the folder's or the nearest parent's) gives `command`, `commit` (or `code`), `machine` and
optionally `what` and `presamples_in_d1` (the methods whose D1 began as d'). Folders under
`table2/` are the like-for-like tables (both methods' D1 begins as d', unless their settings
say otherwise) and come first; every other one was made with the baseline without d', and its
columns are relabelled so. A folder with `paired.md` (benchmarks/paired_switch.py: one switch,
runs paired by seed) is shown with its settings.json after the tables. The other JSON records
are listed with what they measure and their machine. Reads JSON and Markdown only: no
simulator, no torch.
"""

import argparse
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results"
OUT = REPO / "docs" / "results.md"
LIKE_FOR_LIKE = "table2"  # the folder the like-for-like tables live under
METHODS = ("proposed", "baseline")
WITHOUT_D1 = {"proposed": "Proposed without d'", "baseline": "Baseline without d' (superseded)"}


class ResultsError(Exception):
    """A results folder the page cannot be made from (one line for the user)."""


@dataclass(frozen=True)
class Table:
    """One Table II folder, as the page shows it."""

    folder: Path  # relative to the results root
    settings: dict
    table: str  # table2.md as written by compare / gather_compare.py
    figure: Path | None  # fig4_compare.png, when there is one

    @property
    def like_for_like(self) -> bool:
        return self.folder.parts[0] == LIKE_FOR_LIKE

    @property
    def with_d1(self) -> set[str]:
        default = list(METHODS) if self.like_for_like else []
        return set(self.settings.get("presamples_in_d1", default))


def find_tables(results: Path) -> list[Table]:
    """Every folder under `results` with a table2.md, like-for-like first, then by path."""
    tables = [read_table(results, path.parent) for path in sorted(results.rglob("table2.md"))]
    return sorted(tables, key=lambda t: (not t.like_for_like, t.folder.as_posix()))


def read_table(results: Path, folder: Path) -> Table:
    figure = folder / "fig4_compare.png"
    return Table(
        folder=folder.relative_to(results),
        settings=settings_of(results, folder),
        table=(folder / "table2.md").read_text().strip(),
        figure=figure if figure.is_file() else None,
    )


def settings_of(results: Path, folder: Path) -> dict:
    """The settings.json of `folder` or of its nearest parent inside `results`, checked."""
    for place in (folder, *folder.parents):
        path = place / "settings.json"
        if path.is_file():
            return checked_settings(path, folder.relative_to(results))
        if place == results:
            break
    raise ResultsError(f"{folder}: table2.md without a settings.json (command, commit, machine)")


def checked_settings(path: Path, folder: Path) -> dict:
    try:
        settings = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ResultsError(f"{path}: not JSON ({e})") from e
    if not isinstance(settings, dict):
        raise ResultsError(f"{path}: not a JSON object")
    settings = dict(settings)
    settings.setdefault("commit", settings.get("code"))
    missing = [key for key in ("command", "commit", "machine") if not settings.get(key)]
    if missing:
        raise ResultsError(f"{path} (for {folder}): no {', '.join(missing)}")
    unknown = set(settings.get("presamples_in_d1", [])) - set(METHODS)
    if unknown:
        raise ResultsError(f"{path}: presamples_in_d1 names {sorted(unknown)}, not a method")
    return settings


def machine_line(machine, load: bool = True) -> str:
    """A machine record (text, or benchmarks/machine.py's dict, or a list of them) in one line;
    a list names each kind of machine once, without the loads."""
    if isinstance(machine, str):
        return machine
    if isinstance(machine, list):
        return "; ".join(sorted({machine_line(m, load=False) for m in machine}))
    if not isinstance(machine, dict):
        return "not recorded"
    cpu = machine.get("cpu") or {}
    cpu = cpu if isinstance(cpu, dict) else {"model name": cpu}
    parts = [
        cpu.get("model name"),
        machine.get("torch_cpu_capability"),
        f"{machine['cpus']} cores" if machine.get("cpus") else None,
        f"{machine['cores_visible']} cores" if machine.get("cores_visible") else None,
        machine.get("device"),
    ]
    parts = [str(p) for p in parts if p]
    if not cpu and machine.get("platform"):
        parts.insert(0, machine["platform"])
    start = machine.get("load_average_at_start")
    if load and start:
        parts.append(f"load {start[0]:.1f} at the start")
    return ", ".join(parts) or "not recorded"


def relabelled(table: str, with_d1: set[str]) -> str:
    """table2.md with each method's columns named for what its D1 held, where it lacked d'."""
    lines = table.splitlines()
    header = lines[0] if lines else ""
    for method in METHODS:
        if method not in with_d1:
            header = header.replace(f"| {method.capitalize()},", f"| {WITHOUT_D1[method]},")
    return "\n".join([header, *lines[1:]])


def link(target: Path, page: Path) -> str:
    return Path(os.path.relpath(target, page.parent)).as_posix()


def table_section(table: Table, results: Path, page: Path) -> list[str]:
    s = table.settings
    lines = [f"### `{table.folder.as_posix()}/`", ""]
    if s.get("what"):
        lines += [s["what"], ""]
    lines += [
        f"- command: `{s['command']}`",
        f"- commit: {s['commit']}",
        f"- machine: {machine_line(s['machine'])}",
    ]
    if s.get("gathered_by"):
        lines.append(f"- gathered by: `{s['gathered_by']}`")
    if not table.like_for_like and "proposed" in table.with_d1:
        lines.append(
            "- only the proposed method's D1 began as d': the gap between the columns "
            "measures d' in D1, not Eq. 1-2's feedback"
        )
    lines += ["", relabelled(table.table, table.with_d1), ""]
    if table.figure is not None:
        target = link(results / table.folder / "fig4_compare.png", page)
        if table.like_for_like:
            lines += [f"![Fig. 4, {table.folder.as_posix()}]({target})", ""]
        else:
            lines += [f"Fig. 4: [{table.folder.as_posix()}/fig4_compare.png]({target})", ""]
    return lines


HEADER = """# Results

Generated from `benchmarks/results/` by `benchmarks/results_doc.py`; do not edit by hand
(`--check` says whether this page is current). What the figures mean: README.md, "Concepts".
Each cell of a Table II is the mean of condition (1) or (2) over seeds (%), its 95 % t
interval, and n, the number of seeds; a run is 100 evaluation trials.
Commands are written in the command line of the current code; the figures were made at the
commit given, and later changes to the code (docs/method.md) make a rerun differ.
"""

LIKE_FOR_LIKE_INTRO = """## Table II, like for like

Both methods run Algorithm 1 with D1 beginning as d' (the 30 pre-samples); the baseline gives
each pre-sample S = 1, as its teaching signals are binary (Section V-A). Each folder holds
table2.md (with the paired difference per seed), compare.json, Fig. 4 and settings.json.
"""

NO_LIKE_FOR_LIKE = """No like-for-like table is recorded yet. README.md, "Reproducing Table II",
gives the commands; their folders go under `benchmarks/results/table2/<preset>_<world>/`.
"""

SUPERSEDED_INTRO = """## Earlier tables: the baseline without d' (superseded)

In every table below the baseline's D1 held its trials alone, without d', so its column is
not the baseline of Table II. Where the proposed method's D1 held d' (the tables so marked),
its 82-95 point lead measures d' in D1, not Eq. 1-2's feedback: it is not the method's
effect. The proposed method's column says "without d'" where its D1 lacked d' too
(`--train_ssd.with_presamples false`, an ablation for both methods). These tables are kept
for the findings they carry (docs/findings.md); they were made in other worlds and at other
code than the current default.
"""


PAIRED_TABLE = "paired.md"  # benchmarks/paired_switch.py's table
PAIRED_RECORD = "paired.json"  # and its record beside it (the machine), shown as the table
SWITCHES_INTRO = """## Switches, like for like

Each measures one switch with everything else held: two sides' runs, one per seed, paired by
seed (benchmarks/paired_switch.py); the difference per seed (first side minus second) and its
95 % t interval. The sides' means are over the paired seeds.
"""


def switch_sections(results: Path) -> list[str]:
    """Every paired.md under `results`, with its folder's settings (command, commit) and the
    machine its paired.json recorded."""
    lines = []
    for path in sorted(results.rglob(PAIRED_TABLE)):
        folder = path.parent
        s = settings_of(results, folder)
        record = json.loads((folder / PAIRED_RECORD).read_text())
        lines += [
            f"### `{folder.relative_to(results).as_posix()}/`",
            "",
            path.read_text().strip(),
            "",
            f"- command: `{s['command']}`",
            f"- commit: {s['commit']}",
            f"- machine: {machine_line(record.get('machine') or s['machine'])}",
            "",
        ]
    return [SWITCHES_INTRO, *lines] if lines else []


def records_section(results: Path, tables: list[Table]) -> list[str]:
    """The JSON records outside the Table II folders: file, what it measures, machine."""
    inside = {results / t.folder for t in tables}
    lines = [
        "## Benchmark records",
        "",
        "Each benchmark writes JSON with its settings and its machine; docs/findings.md cites",
        'them by file name. "what" is the record\'s own description, where it has one.',
        "",
        "| record | what | machine |",
        "|---|---|---|",
    ]
    for path in sorted(results.rglob("*.json")):
        if path.name in ("settings.json", PAIRED_RECORD) or any(
            folder == path.parent or folder in path.parents for folder in inside
        ):
            continue
        what, machine = record_facts(path)
        lines.append(f"| `{path.relative_to(results).as_posix()}` | {what} | {machine} |")
    return [*lines, ""]


def record_facts(path: Path) -> tuple[str, str]:
    try:
        record = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ResultsError(f"{path}: not JSON ({e})") from e
    if not isinstance(record, dict):
        return "-", "not recorded"
    settings = record.get("settings")
    what = record.get("benchmark") or record.get("what") or record.get("command")
    if not what and isinstance(settings, dict):
        what = settings.get("command") or settings.get("what")
    machine = record.get("machine", record.get("machines"))
    return (str(what).replace("|", "/") if what else "-"), machine_line(machine).replace("|", "/")


def render(results: Path = RESULTS, page: Path = OUT) -> str:
    """The whole page for the results under `results`, linked from where `page` lies."""
    tables = find_tables(results)
    fair = [t for t in tables if t.like_for_like]
    lines = [HEADER, LIKE_FOR_LIKE_INTRO]
    if not fair:
        lines.append(NO_LIKE_FOR_LIKE)
    for table in fair:
        lines += table_section(table, results, page)
    lines += switch_sections(results)
    lines.append(SUPERSEDED_INTRO)
    for table in tables:
        if not table.like_for_like:
            lines += table_section(table, results, page)
    lines += records_section(results, tables)
    return "\n".join(lines).rstrip() + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=RESULTS, help="the results folder")
    parser.add_argument("--out", type=Path, default=OUT, help="the page to write")
    parser.add_argument("--check", action="store_true", help="exit 1 if --out is not current")
    args = parser.parse_args(argv)
    if not args.results.is_dir():
        print(f"results_doc: {args.results} is not a folder", file=sys.stderr)
        return 2
    try:
        text = render(args.results.resolve(), args.out.resolve())
    except ResultsError as e:
        print(f"results_doc: {e}", file=sys.stderr)
        return 2
    if args.check:
        current = args.out.is_file() and args.out.read_text() == text
        if not current:
            print(
                f"results_doc: {args.out} is stale; run python -m benchmarks.results_doc",
                file=sys.stderr,
            )
        return 0 if current else 1
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""One switch, measured like for like: runs A against runs B, paired by seed.

Each side is a set of finished runs, one per seed (`NAME=DIR` where DIR holds seed<k>/, each
a run root with its metrics.jsonl). Every run's final evaluation gives its figures; the two
sides' runs of one seed share everything but the switch (same inputs, same seed), so the
difference per seed (A - B) and its 95 % t interval say what the switch does. Each run's
condition (1) carries its Wilson interval, each side its mean and t interval over seeds.

    .venv/bin/python -m benchmarks.paired_switch bf16=ROOT_A fp32=ROOT_B --what "..." \
        --out benchmarks/results/<name>/paired.json   (paired.md beside it)
"""

import argparse
import json
import os
import re
from pathlib import Path

from benchmarks.common import machine_record
from siamgrasp.datasets.metrics import EVAL_EVENT, events_of
from siamgrasp.statistics import t_interval, wilson_interval
from siamgrasp.viz.run_data import own_events

# The final figures each side reports (a run's last evaluation).
FIGURES = ("cond1", "cond2", "position_ok", "angle_ok")
SEED_DIR = re.compile(r"seed(\d+)$")


def final_figures(run: Path) -> dict | None:
    """A run's last evaluation (figures, its Wilson interval of cond. 1), None if it has none."""
    evals = events_of(own_events(run), EVAL_EVENT)
    if not evals:
        return None
    last = max(evals, key=lambda e: e["ssd_iterations"])
    figures = {k: last[k] for k in (*FIGURES, "ssd_iterations", "trials")}
    figures["cond1_wilson95"] = wilson_interval(
        round(last["cond1"] * last["trials"]), last["trials"]
    )
    return figures


def side(directory: Path, iterations: int | None) -> dict[int, dict]:
    """seed -> final figures of every run under `directory` that finished `iterations`."""
    runs = {}
    for run in sorted(directory.glob("seed*")):
        match = SEED_DIR.search(run.name)
        figures = final_figures(run) if match else None
        if figures and (iterations is None or figures["ssd_iterations"] == iterations):
            runs[int(match.group(1))] = figures
    return runs


def paired(a: dict[int, dict], b: dict[int, dict]) -> dict:
    """Per figure, the per-seed difference a - b over the seeds both have, with its t interval."""
    seeds = sorted(set(a) & set(b))
    record: dict = {"seeds": seeds}
    for figure in FIGURES:
        diffs = [a[s][figure] - b[s][figure] for s in seeds]
        if diffs:
            record[figure] = t_interval(diffs) | {"per_seed": [round(d, 4) for d in diffs]}
    return record


def comparison(what: str, sides: dict[str, dict[int, dict]]) -> dict:
    """The record of two sides (name -> seed -> final figures): each side's runs and its
    means over the seeds both sides finished, and the paired difference (first - second)."""
    (_, a), (_, b) = sides.items()
    both = paired(a, b)
    return {
        "what": what,
        "sides": {
            name: {
                "runs": {str(s): r for s, r in runs.items()},
                "over_paired_seeds": over_seeds([runs[s] for s in both["seeds"]]),
            }
            for name, runs in sides.items()
        },
        "paired": both,
    }


def over_seeds(runs: list[dict]) -> dict:
    return {figure: t_interval([r[figure] for r in runs]) for figure in FIGURES} if runs else {}


def markdown(record: dict) -> str:
    (name_a, a), (name_b, b) = record["sides"].items()
    lines = [
        record["what"],
        "",
        f"| seed | {name_a} cond. (1) [Wilson 95 %] | {name_b} cond. (1) [Wilson 95 %] "
        f"| {name_a} - {name_b} (points) | {name_a} / {name_b} cond. (2) |",
        "|---|---|---|---|---|",
    ]
    for seed in record["paired"]["seeds"]:
        ra, rb = a["runs"][str(seed)], b["runs"][str(seed)]
        lines.append(
            f"| {seed} | {_rate(ra)} | {_rate(rb)} | {100 * (ra['cond1'] - rb['cond1']):+.0f} "
            f"| {100 * ra['cond2']:.0f} / {100 * rb['cond2']:.0f} % |"
        )
    diff = record["paired"].get("cond1")
    if diff:
        lines.append(
            f"| mean [95 % t], n = {diff['n']} | {_mean(a['over_paired_seeds']['cond1'])} "
            f"| {_mean(b['over_paired_seeds']['cond1'])} | {_mean(diff, signed=True)} | |"
        )
    return "\n".join(lines) + "\n"


def _rate(run: dict) -> str:
    low, high = run["cond1_wilson95"]
    return f"{100 * run['cond1']:.0f} % [{100 * low:.0f}, {100 * high:.0f}]"


def _mean(interval: dict, signed: bool = False) -> str:
    sign = "+" if signed else ""
    values = [100 * interval[k] for k in ("mean", "low", "high")]
    return f"{values[0]:{sign}.1f} [{values[1]:{sign}.1f}, {values[2]:{sign}.1f}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("a", help="NAME=DIR: the side with the switch on (DIR/seed<k>/)")
    parser.add_argument("b", help="NAME=DIR: the side it is measured against")
    parser.add_argument("--what", required=True, help="what the switch is, for the table")
    parser.add_argument("--iterations", type=int, default=None, help="only runs that finished")
    parser.add_argument("--out", type=Path, required=True, help="paired.json (paired.md beside)")
    args = parser.parse_args()
    machine = machine_record()
    sides = {}
    for spec in (args.a, args.b):
        name, sep, directory = spec.partition("=")
        if not sep or not Path(directory).is_dir():
            parser.error(f"{spec!r} is not NAME=DIR with an existing DIR")
        if name in sides:
            parser.error(f"the two sides need two names, got {name!r} twice")
        sides[name] = side(Path(directory), args.iterations)
    record = comparison(args.what, sides)
    if not record["paired"]["seeds"]:
        finished = "; ".join(f"{n}: seeds {sorted(r)}" for n, r in sides.items())
        parser.error(f"no seed finished on both sides ({finished})")
    record["machine"] = machine | {"load_average_at_end": os.getloadavg()}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
    args.out.with_suffix(".md").write_text(markdown(record))
    print(markdown(record))


if __name__ == "__main__":
    main()

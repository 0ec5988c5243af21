"""One table over seeds from single-rung ladder records (bench_ladder.py --rungs R7 --seed k).

Each record in the given folders is one `bench_ladder.py` call; their rungs are grouped by
(rung, design) over the seeds, with each run's Wilson interval and, over the seeds, the mean
and the 95 % t interval of every figure. Writes the JSON summary and prints a README table.

    .venv/bin/python -m benchmarks.gather_ladder benchmarks/results/ladder_r7 \\
        benchmarks/results/ladder_r8 --out benchmarks/results/bench_ladder_online.json
"""

import argparse
import json
from pathlib import Path

from siamgrasp.pipeline.compare import FIGURES
from siamgrasp.statistics import t_interval


def gather(folders: list[Path]) -> dict:
    """{"R7 center": {"name", "runs": [...], <figure>: t interval, ...}, ...}."""
    groups: dict[str, dict] = {}
    for path in sorted(p for folder in folders for p in folder.glob("*.json")):
        record = json.loads(path.read_text())
        design, seed = record["settings"]["world"]["optimum"], record["settings"]["seed"]
        for rung, figures in record["rungs"].items():
            group = groups.setdefault(f"{rung} {design}", {"name": figures["name"], "runs": []})
            run = {k: figures[k] for k in ("cond1_wilson95", "eval_trials", *FIGURES)}
            group["runs"].append({"seed": seed, "record": str(path), **run})
    for group in groups.values():
        group["runs"].sort(key=lambda r: r["seed"])
        for figure in FIGURES:
            values = [r[figure] for r in group["runs"] if r.get(figure) is not None]
            group[figure] = t_interval(values)
    return groups


def table_markdown(groups: dict) -> str:
    lines = [
        "| rung, design | what | n | cond. (1) mean [95 % t] | runs [Wilson 95 %] "
        "| within 1 cm | within 5 deg | median pos. / angle error | as held |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for key, g in groups.items():
        c = g["cond1"]
        runs = "; ".join(
            f"{100 * r['cond1']:.0f} [{100 * r['cond1_wilson95'][0]:.0f}, "
            f"{100 * r['cond1_wilson95'][1]:.0f}]"
            for r in g["runs"]
        )
        interval = f" [{100 * c['low']:.0f}, {100 * c['high']:.0f}]" if c["n"] > 1 else ""
        lines.append(
            f"| {key} | {g['name']} | {c['n']} | {100 * c['mean']:.0f} %{interval} | {runs} "
            f"| {100 * g['position_ok']['mean']:.0f} % | {100 * g['angle_ok']['mean']:.0f} % "
            f"| {g['median_position_error_cm']['mean']:.2f} cm / "
            f"{g['median_angle_error_deg']['mean']:.1f} deg "
            f"| {100 * g['held_cond1']['mean']:.0f} % |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("folders", type=Path, nargs="+")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    groups = gather(args.folders)
    args.out.write_text(json.dumps(groups, indent=2, sort_keys=True) + "\n")
    print(table_markdown(groups))


if __name__ == "__main__":
    main()

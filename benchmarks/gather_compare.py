"""compare.json, table2.md and Fig. 4 for every run already under a sweep's root.

`siamgrasp compare` writes them for the runs it ran; runs made by separate calls (a queue,
a later baseline, a run stopped early) are gathered here from their own metrics logs,
ROOT/<object>-<optimum>/<method>/seed<k>/metrics.jsonl, exactly as `compare` summarises them.
A run stopped early is summarised by its last evaluation (its `ssd_iterations` say where).
The run directories are not committed: a run found only in ROOT/compare_events.jsonl (an
earlier gathering, a fresh checkout) keeps its events there, so a new seed joins them.

    .venv/bin/python -m benchmarks.gather_compare ROOT
"""

import argparse
from pathlib import Path

from siamgrasp.errors import SiamgraspError
from siamgrasp.pipeline.compare import PAIRED, gather


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("root", type=Path)
    args = parser.parse_args(argv)
    try:
        summary = gather(args.root)
    except SiamgraspError as error:  # a malformed events file, no run there: one line, exit 2
        parser.error(str(error))
    for design, methods in summary.items():
        for method, entry in methods.items():
            if method == PAIRED:  # the paired difference, not a method's runs
                continue
            finals = [(r["run"], r["ssd_iterations"], r["cond1"]) for r in entry["runs"]]
            print(design, method, finals)


if __name__ == "__main__":
    main()

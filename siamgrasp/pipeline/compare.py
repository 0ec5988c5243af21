"""`siamgrasp compare`: proposed against baseline over objects and seeds (Table II, Fig. 4).

Each (object, optimum, method, seed) is one run of Algorithm 1 in its own run directory
`R/<object>-<optimum>/<method>/seed<k>`; re-running reuses every finished stage. The figures
are gathered from the runs' evaluation events.
"""

import dataclasses
import json
from collections.abc import Callable, Sequence
from pathlib import Path

from tqdm import tqdm

from siamgrasp.config_checks import require
from siamgrasp.datasets.metrics import (
    COLLECT_EVENT,
    EVAL_EVENT,
    NO_KIND,
    PER_KIND,
    SN_REFUSED,
    events_of,
    run_events,
    sample_efficiency,
)
from siamgrasp.errors import DatasetError
from siamgrasp.pipeline.executors import run_jobs
from siamgrasp.pipeline.run_config import RunConfig
from siamgrasp.pipeline.train_ssd import METHODS
from siamgrasp.sim import WorldConfig
from siamgrasp.sim.config import KIND_SEPARATOR
from siamgrasp.statistics import t_interval, wilson_interval
from siamgrasp.viz.figures import figure4, save_figure
from siamgrasp.viz.report import table2_markdown
from siamgrasp.viz.run_data import load_event_log, own_events

# Final figures summarised over seeds: the two conditions, then condition (1)'s two halves.
FIGURES = (
    "cond1",
    "cond2",
    "position_ok",
    "angle_ok",
    "median_position_error_cm",
    "median_angle_error_deg",
    "held_cond1",
)


def compare(
    root: Path,
    base: RunConfig,
    *,
    designs: Sequence[tuple[str, str]],
    seeds: Sequence[int],
    methods: Sequence[str] = METHODS,
    workers: int = 1,
    executor: str = "local",
    ray_address: str | None = None,
    log: Callable[[str], None] = print,
) -> dict:
    """Run every design x method x seed; write Table II, Fig. 4 and a JSON summary under root.

    The runs go to `executor` (`executors.py`): "local" runs `workers` at once in worker
    processes, "ray" submits each as a Ray task (to the cluster at `ray_address`, else a local
    one of `workers` CPUs). With more than one run at a time each run uses the sequential
    schedule (one core per run; the schedules give identical versions). Finished runs are
    found by their provenance and resumed runs end as uninterrupted ones, so the figures are
    the same for every executor and worker count.
    """
    require(
        base.teacher == "sn",
        "compare runs the method (teacher sn); the oracle teacher is a diagnostic for `run` "
        "and benchmarks/bench_ladder.py",
    )
    parallel = workers > 1 or executor != "local"
    jobs = []
    for obj, optimum in designs:
        for method in methods:
            for seed in seeds:
                config = design_config(base, obj, optimum, method, sequential=parallel)
                jobs.append((root / run_name(obj, optimum, method, seed), config, seed))
    bar = tqdm(total=len(jobs), desc=f"compare ({executor})", unit="run")

    def done(index: int, events: list[dict]) -> None:
        final = events_of(events, EVAL_EVENT)[-1:]
        bar.update(1)
        bar.set_postfix(
            run=jobs[index][0].relative_to(root), cond1=final[0]["cond1"] if final else "-"
        )

    results = run_jobs(
        jobs, executor=executor, workers=workers, ray_address=ray_address, on_done=done
    )
    bar.close()
    return write_comparison(root, [event for events in results for event in events])


def design_config(
    base: RunConfig, obj: str, optimum: str, method: str, sequential: bool
) -> RunConfig:
    """One run of a sweep: the base with its object, design and method (and the sequential
    schedule when runs share the cores, one core each)."""
    return dataclasses.replace(
        base,
        method=method,
        schedule="sequential" if sequential else base.schedule,
        world=dataclasses.replace(base.world, object=obj, optimum=optimum),
    )


# Every run's events, each run's log whole and in turn: the figures can be made again from it.
EVENTS_FILE = "compare_events.jsonl"


def run_name(obj: str, optimum: str, method: str, seed: int) -> str:
    """A run's directory under the sweep's root, which names it in the summary."""
    return f"{obj}-{optimum}/{method}/seed{seed}"


def write_comparison(root: Path, events: list[dict]) -> dict:
    events = run_events(events)  # the runs' own: a standalone evaluation is no seed
    root.mkdir(parents=True, exist_ok=True)
    (root / EVENTS_FILE).write_text("".join(json.dumps(e, sort_keys=True) + "\n" for e in events))
    save_figure(figure4(events, "cylinder"), root / "fig4_compare.png")
    summary = summarise(events)
    table = table2_markdown(events, default_object="cylinder")
    paired = paired_markdown(summary)
    (root / "table2.md").write_text(f"{table}\n\n{paired}\n" if paired else f"{table}\n")
    (root / "compare.json").write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n")
    return summary


def gather(root: Path) -> dict:
    """write_comparison for every run under root, made by separate calls or gathered before.

    A run's own directory (root/<run_name>/metrics.jsonl) is its log; a run found only in
    the events an earlier gathering wrote keeps those (the run directories hold datasets and
    are not shared with the figures), so a new seed is added beside them.
    """
    logs = sorted(p.parent for p in root.glob("*/*/seed*/metrics.jsonl"))
    # Each run's own events, each once (a standalone evaluate or a --redo adds no seed).
    logged = {str(run.relative_to(root)): own_events(run) for run in logs}
    runs = _split_by_run(root / EVENTS_FILE) | logged  # the gathered order, new runs after
    if not runs:  # a mistyped root: write no empty figures there
        raise DatasetError(f"no run under {root}: no */*/seed*/metrics.jsonl, no {EVENTS_FILE}")
    return write_comparison(root, [event for events in runs.values() for event in events])


def _split_by_run(path: Path) -> dict[str, list[dict]]:
    """The events file split back into runs. It holds each run's log whole, in turn, and a
    log opens with a collect event naming its run; an event that names none (a training
    step) belongs to the run named last."""
    runs: dict[str, list[dict]] = {}
    current = None
    for event in load_event_log(path):
        if "method" in event:
            current = run_name(event["object"], event["optimum"], event["method"], event["seed"])
        if current is None:
            raise DatasetError(f"{path}: its first event names no run")
        runs.setdefault(current, []).append(event)
    return runs


def summarise(events: list[dict]) -> dict:
    """Final figures per design and method: mean and 95% t interval over seeds, and each
    run's Wilson interval of condition (1) and sample efficiency (`metrics.sample_efficiency`)."""
    events = run_events(events)
    final: dict[tuple, dict] = {}
    for event in events_of(events, EVAL_EVENT):
        key = _run_key(event)
        if key not in final or event["ssd_iterations"] >= final[key]["ssd_iterations"]:
            final[key] = event
    summary: dict = {}
    for key, event in sorted(final.items()):
        obj, optimum, method, _ = key
        entry = summary.setdefault(f"{obj}-{optimum}", {}).setdefault(method, {"runs": []})
        run_figures = {
            k: event.get(k) for k in ("seed", "ssd_iterations", "trials", PER_KIND, *FIGURES)
        }
        run_figures["run"] = run_name(obj, optimum, method, event["seed"])
        run_figures["cond1_wilson95"] = wilson_interval(
            round(event["cond1"] * event["trials"]), event["trials"]
        )
        run_figures |= sample_efficiency(e for e in events if _run_key(e) == key)
        entry["runs"].append(run_figures)
    for (obj, optimum, method, seed), scenes in _collect_events(events).items():
        entry = summary.get(f"{obj}-{optimum}", {}).get(method)
        for run_figures in entry["runs"] if entry else []:
            if run_figures["seed"] == seed:
                run_figures["ssd_share_per_scene"] = [round(e["ssd_share"], 3) for e in scenes]
                refused = [e[SN_REFUSED] for e in scenes if SN_REFUSED in e]  # proposed only
                if refused:
                    run_figures["sn_updates_refused"] = sum(refused)
    for methods in summary.values():
        for entry in methods.values():
            entry.update(_over_seeds(entry["runs"]))
            kinds = {name for r in entry["runs"] for name in r.get(PER_KIND) or {}} - {NO_KIND}
            if kinds:  # a mixed cell: each kind's figures over the seeds, as for the cell
                entry[PER_KIND] = {
                    name: _over_seeds(
                        [(r.get(PER_KIND) or {}).get(name, {}) for r in entry["runs"]]
                    )
                    for name in sorted(kinds)
                }
        if set(METHODS) <= set(methods):
            methods[PAIRED] = paired_difference(methods["proposed"], methods["baseline"])
    return summary


# The like-for-like comparison: per seed, proposed minus baseline (the same seed's inputs, the
# method the one switch), over the seeds both methods ran.
PAIRED = "paired_difference"
PAIRED_FIGURES = ("cond1", "cond2")


def paired_difference(proposed: dict, baseline: dict) -> dict:
    """Each figure's per-seed difference (proposed - baseline) and their mean with its 95 % t
    interval, over the seeds both methods have; "seeds" names them."""
    by_seed = [{r["seed"]: r for r in entry["runs"]} for entry in (proposed, baseline)]
    seeds = sorted(set(by_seed[0]) & set(by_seed[1]))
    paired: dict = {"seeds": seeds}
    for figure in PAIRED_FIGURES:
        diffs = [by_seed[0][s][figure] - by_seed[1][s][figure] for s in seeds]
        if diffs:
            paired[figure] = t_interval(diffs) | {"per_seed": [round(d, 4) for d in diffs]}
    return paired


def paired_markdown(summary: dict) -> str:
    """Table II's claim, per design: the paired difference of condition (1) (points) with its
    95 % t interval, and whether the interval lies above zero."""
    lines = [
        "| Design | seeds | proposed - baseline, cond. 1 (points) [95 % t] | per seed "
        "| above zero | proposed - baseline, cond. 2 (points) |",
        "|---|---|---|---|---|---|",
    ]
    for design, methods in sorted(summary.items()):
        paired = methods.get(PAIRED)
        if not paired or "cond1" not in paired:
            continue
        c1, c2 = paired["cond1"], paired.get("cond2")
        interval = f"{100 * c1['mean']:+.1f} " + (
            f"[{100 * c1['low']:+.1f}, {100 * c1['high']:+.1f}]" if c1["n"] > 1 else "(one seed)"
        )
        verdict = _verdict(c1)
        per_seed = ", ".join(f"{100 * d:+.0f}" for d in c1["per_seed"])
        cond2 = f"{100 * c2['mean']:+.1f}" if c2 else "-"
        lines.append(
            f"| {design} | {len(paired['seeds'])} | {interval} | {per_seed} | {verdict} | {cond2} |"
        )
    return "\n".join(lines) if len(lines) > 2 else ""


def _verdict(interval: dict) -> str:
    """Confirmed where the whole interval is above zero; a single seed decides nothing."""
    if interval["n"] < 2:
        return "n = 1: open"
    if interval["low"] > 0:
        return "confirmed"
    return "not confirmed" if interval["mean"] <= 0 or interval["low"] <= 0 else "open"


def _over_seeds(runs: list[dict]) -> dict:
    """Each final figure's mean and 95 % t interval over the runs' (seeds') values; a figure
    a run lacks (a kind its evaluation never met) is missing there, not 0."""
    values = {c: [r[c] for r in runs if r.get(c) is not None] for c in FIGURES}
    return {c: t_interval(v) for c, v in values.items() if v}


def _run_key(event: dict) -> tuple:
    """(object, optimum, method, seed): the run an event of a sweep names."""
    return tuple(event.get(k) for k in ("object", "optimum", "method", "seed"))


def _collect_events(events: list[dict]) -> dict[tuple, list[dict]]:
    """Per run, its collect events (one per scene: the SSD's share, the SN guard) in order."""
    runs: dict[tuple, dict[int, dict]] = {}
    for event in (e for e in events_of(events, COLLECT_EVENT) if "method" in e):
        key = (event["object"], event["optimum"], event["method"], event["seed"])
        runs.setdefault(key, {})[event["scene"]] = event
    return {key: [by_scene[s] for s in sorted(by_scene)] for key, by_scene in runs.items()}


def parse_designs(objects: str, optima: str) -> list[tuple[str, str]]:
    """`cylinder,pen` x `center` -> designs; the cylinder also takes left and right. The comma
    separates runs here, so a mixed scene joins its kinds with "+": `ladle+rice_paddle` is one
    run of world.object "ladle,rice_paddle" (Table II's "ladle and rice paddle")."""
    designs = []
    for obj in (o.replace("+", KIND_SEPARATOR) for o in objects.split(",")):
        for optimum in optima.split(","):
            if obj != "cylinder" and optimum != "center":
                continue  # only the cylinder has left / right designs
            WorldConfig(object=obj, optimum=optimum)  # a bad name is a one-line error here
            designs.append((obj, optimum))
    return designs

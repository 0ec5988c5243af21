"""`siamgrasp report`: the paper's figures and Table II for one run, gathered in report.md.

Writes into `out_dir` (default R/report): fig4_success_rate, fig5_ssd_predictions and
fig6_feature_space (each as .png and .pdf) and report.md, which names the versions and seeds
behind each figure.
Reads the run read-only; a part without data (no metrics, no SN) gets a figure saying so
and "n/a" in Table II.
"""

from collections import defaultdict
from pathlib import Path

import numpy as np

from siamgrasp import __version__
from siamgrasp.datasets import RunStore, VersionInfo, read_side_images, read_top_images
from siamgrasp.datasets.features import BOX, OPTIMUM_POSE, POSE, SIM_KNOWN, SUCCESS
from siamgrasp.datasets.metrics import (
    COLLECT_EVENT,
    EFFICIENCY_THRESHOLD,
    EVAL_EVENT,
    FIRST_REACHED,
    NO_KIND,
    PER_KIND,
    PER_SIZE,
    STAYS_FROM,
    events_of,
    sample_efficiency,
)
from siamgrasp.statistics import t_interval
from siamgrasp.viz.candidates import CandidatePredictor
from siamgrasp.viz.figures import (
    GROUPS,
    Fig5Panel,
    Fig6Data,
    figure4,
    figure5,
    figure6,
    object_label,
    offset_groups,
    representatives,
    save_figure,
)
from siamgrasp.viz.geometry import signed_offset_cm
from siamgrasp.viz.run_data import (
    METRICS_FILE,
    TrialHistory,
    describe,
    embed,
    embed_trials,
    load_run,
    short_hash,
)

FIG4, FIG5, FIG6 = "fig4_success_rate.png", "fig5_ssd_predictions.png", "fig6_feature_space.png"
FIG5_TRIALS = 4  # camera-1 panels in Fig. 5
METHODS = ("baseline", "proposed")  # Table II's column order (the paper's: baseline -> proposed)


def write_report(root: Path, out_dir: Path | None = None) -> Path:
    """Write the figures and report.md of run `root` into `out_dir`; returns report.md's path."""
    store = RunStore(Path(root))
    out_dir = Path(out_dir) if out_dir is not None else store.root / "report"
    out_dir.mkdir(parents=True, exist_ok=True)
    run = load_run(store)
    history, events, sn = run.history, run.own_events, run.sn
    save_figure(figure4(events, run_object(history)), out_dir / FIG4)
    panels = fig5_panels(store, history)
    save_figure(figure5(panels), out_dir / FIG5)
    fig6 = fig6_data(history, sn, run.presamples)
    save_figure(figure6(fig6), out_dir / FIG6)
    sections = [
        _header(store, history),
        _fig4_section(events),
        _collection_section(events),
        _fig5_section(history, panels),
        _fig6_section(history, sn, run.presample_info, fig6),
        _table2_section(events, run_object(history)),
        _efficiency_section(events),
        _standalone_section(run.standalone_evaluations),
        _versions_section(store),
    ]
    path = out_dir / "report.md"
    path.write_text("\n\n".join(sections) + "\n")
    return path


# ---- data of the figures -----------------------------------------------------------------


def fig5_rows(table: dict, n: int = FIG5_TRIALS) -> np.ndarray:
    """`n` trials spread evenly over the history, successful ones (with a ground truth) first."""
    success = np.flatnonzero(table[SUCCESS].astype(bool))
    pool = success if len(success) else np.arange(len(table["index"]))
    picks = np.unique(np.round(np.linspace(0, len(pool) - 1, min(n, len(pool)))).astype(int))
    return pool[picks]


def fig5_panels(store: RunStore, history: TrialHistory) -> list[Fig5Panel]:
    table, predictor = history.table, CandidatePredictor(store)
    rows = fig5_rows(table)
    panels = []
    for row, image in zip(rows, read_top_images(history.info.path, rows), strict=True):
        version = history.versions[int(history.first_version[row])]
        found = predictor(version, image)
        source = f"candidates of {found.checkpoint}" if found else "no SSD candidates"
        caption = (
            f"trial {int(table['index'][row])} (scene {int(table['episode_index'][row])}), "
            f"S={float(table['grasp.score'][row]):.2f}",
            f"from {version.ref}; {source}",
        )
        success = bool(table[SUCCESS][row])
        panels.append(Fig5Panel(image, table[BOX][row], success, found, caption))
    return panels


def trial_offsets(table: dict, rows: np.ndarray) -> np.ndarray:
    """Signed offsets (cm) along the object of frames `rows`; NaN without simulator truth."""
    offsets = signed_offset_cm(table[POSE][rows], table[OPTIMUM_POSE][rows])
    return np.where(table[SIM_KNOWN][rows].astype(bool), offsets, np.nan)


def fig6_data(history: TrialHistory, sn, presamples: list) -> Fig6Data:
    """Successful trials' SN points grouped by offset, the pre-samples, one thumbnail a group."""
    table, path = history.table, history.info.path
    rows = np.flatnonzero(table[SUCCESS].astype(bool))
    points = embed_trials(sn, path, rows)
    pre_images = np.stack([p.image_side for p in presamples]) if presamples else np.zeros(0)
    pre_points = embed(sn, pre_images)
    if points is None or len(points) == 0:
        return Fig6Data.empty(sn[0].ref if sn else "no SN")
    offsets = trial_offsets(table, rows)
    chosen = representatives(points, offsets)
    images = read_side_images(path, rows[list(chosen.values())]) if chosen else []
    return Fig6Data(
        points=points,
        offset_cm=offsets,
        thumbnails=dict(zip(chosen, images, strict=True)),
        trial_index=table["index"][rows],
        presample_points=np.zeros((0, 2)) if pre_points is None else pre_points,
        presample_optimal=np.array([p.optimal for p in presamples], dtype=bool),
        sn_ref=sn[0].ref,
    )


def run_object(history: TrialHistory) -> str:
    """'cylinder' or 'cylinder (left optimum)' (`object_label`), from a trials version's
    config (`world`)."""
    for info in reversed(list(history.versions.values())):
        world = info.config.get("world")
        if isinstance(world, dict) and isinstance(world.get("object"), str):
            return object_label(world)
    return "unknown object"


# ---- Table II ----------------------------------------------------------------------------


def final_rates(events: list[dict], condition: str, default_object: str) -> dict:
    """{(row label, method): [rate % per seed]} from each seed's last evaluation; a cell of
    several kinds or sizes adds a row per kind or size (`table_rows`)."""
    last: dict[tuple[str, str, object], tuple[float, float]] = {}
    for order, event in enumerate(events_of(events, EVAL_EVENT)):
        method, seed = str(event.get("method", "proposed")), event.get("seed")
        progress = float(event.get("ssd_iterations", event.get("scene", order)))
        for label, figures in table_rows(event, object_label(event, default_object)):
            if not isinstance(figures.get(condition), int | float):
                continue
            key = (label, method, seed)
            if key not in last or progress >= last[key][0]:
                last[key] = (progress, 100.0 * float(figures[condition]))
    rates: dict[tuple[str, str], list[float]] = defaultdict(list)
    for (label, method, _), (_, rate) in sorted(last.items(), key=lambda kv: str(kv[0])):
        rates[(label, method)].append(rate)
    return rates


def table_rows(event: dict, label: str) -> list[tuple[str, dict]]:
    """An eval event's rows of Table II: the cell, then each kind of a mixed cell ("ladle and
    rice paddle: ladle") and each size of a sized one ("cylinder (sizes 0.7,1,1.3): x0.7"),
    from the event's per-kind and per-size figures (trials against no object left out)."""
    rows = [(label, event)]
    for breakdown, prefix in ((PER_KIND, ""), (PER_SIZE, "x")):
        for name, figures in event.get(breakdown, {}).items():
            if name != NO_KIND:
                rows.append((f"{label}: {prefix}{name.replace('_', ' ')}", figures))
    return rows


def _cell(values: list[float] | None) -> str:
    """One run's rate, or the mean over seeds with its 95 % t interval and n."""
    if not values:
        return "n/a"
    if len(values) == 1:
        return f"{values[0]:.1f}"
    ci = t_interval(values)
    return f"{ci['mean']:.1f} [{ci['low']:.1f}, {ci['high']:.1f}], n={ci['n']}"


def table2_markdown(events: list[dict], default_object: str) -> str:
    """Table II: condition-(1) success (%) per object, baseline and proposed (plus cond. 2)."""
    cond1 = final_rates(events, "cond1", default_object)
    cond2 = final_rates(events, "cond2", default_object)
    held = final_rates(events, "held_cond1", default_object)
    labels = sorted({label for label, _ in cond1} | {label for label, _ in cond2})
    lines = [
        "| Object | Baseline, cond. 1 (%) | Proposed, cond. 1 (%) "
        "| Baseline, cond. 2 (%) | Proposed, cond. 2 (%) "
        "| Baseline, cond. 1 as held (%) | Proposed, cond. 1 as held (%) |",
        "|---|---|---|---|---|---|---|",
    ]
    for label in labels or [default_object]:
        cells = [_cell(rates.get((label, m))) for rates in (cond1, cond2, held) for m in METHODS]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


# ---- report.md sections ------------------------------------------------------------------


def _header(store: RunStore, history: TrialHistory) -> str:
    success = history.table[SUCCESS].astype(bool)
    return (
        f"# siamgrasp run report\n\n"
        f"Run directory: `{store.root}`; made by siamgrasp {__version__} from the versions "
        f"listed below (read only). Trial history: {describe(history.info)}, "
        f"{history.n} trials in {len(np.unique(history.table['episode_index']))} scenes, "
        f"{int(success.sum())} successful."
    )


def _metrics_sources(events: list[dict]) -> str:
    evals = events_of(events, EVAL_EVENT)
    if not evals:
        return f"`{METRICS_FILE}` has no evaluation events."
    methods = sorted({str(e.get("method", "proposed")) for e in evals})
    seeds = sorted({str(e["seed"]) for e in evals if "seed" in e}) or ["not recorded"]
    return (
        f"Made from `{METRICS_FILE}`: {len(evals)} evaluation events, methods "
        f"{', '.join(methods)}, seeds {', '.join(seeds)}."
    )


def _fig4_section(events: list[dict]) -> str:
    return (
        f"## Fig. 4: success rate against SSD training iterations\n\n![Fig. 4]({FIG4})\n\n"
        "Solid: condition (1), a successful grasp within 5 deg and 1.0 cm of the designed "
        "optimum; dashed: condition (2), any successful grasp. Each point is the mean over "
        "the seeds evaluated at that iteration; with several seeds the band is the 95 % t "
        f"interval of that mean. Vector copy: {Path(FIG4).with_suffix('.pdf')}. "
        f"{_metrics_sources(events)}"
    )


def _collection_section(events: list[dict]) -> str:
    """Per scene: how many trials were the SSD's candidates (Algorithm 1) and how many random."""
    scenes = events_of(events, COLLECT_EVENT)
    if not scenes:
        return "## Collection\n\nNo per-scene collection events in the metrics."
    rows = [
        f"| {e['scene']} | {e['trials']} | {e['successes']} | {e['ssd_proposed']} "
        f"| {100.0 * e['ssd_share']:.0f} |"
        for e in scenes
    ]
    return (
        "## Collection: trials proposed by the SSD per scene\n\n"
        "| scene | trials | successes | SSD candidates | share (%) |\n|---|---|---|---|---|\n"
        + "\n".join(rows)
    )


def _fig5_section(history: TrialHistory, panels: list[Fig5Panel]) -> str:
    shown = "; ".join(f"{p.caption[0]}, {p.caption[1]}" for p in panels) or "none"
    return (
        f"## Fig. 5: SSD predictions during training\n\n![Fig. 5]({FIG5})\n\n"
        f"Camera-1 images of {describe(history.info)}. Candidates are re-predicted by the "
        "SSD checkpoint that the trial's collect version names as its input; without one only "
        f"the tried grasp is drawn. Trials shown: {shown}."
    )


def _fig6_section(history: TrialHistory, sn, presample_info, data: Fig6Data) -> str:
    counts = np.bincount(offset_groups(data.offset_cm), minlength=len(GROUPS))
    groups = ", ".join(f"{name}: {int(n)}" for (name, _, _), n in zip(GROUPS, counts, strict=True))
    return (
        f"## Fig. 6: the SN feature space\n\n![Fig. 6]({FIG6})\n\n"
        f"Successful trials of {describe(history.info)} embedded by "
        f"{describe(sn[0] if sn else None)}; pre-samples from {describe(presample_info)}. "
        "Groups by the simulator's ground truth: d is the grasp's signed offset from the "
        "optimum along the object's long axis (the axis at the optimum's theta + 90 deg, "
        f"theta taken modulo 180 deg, so the sides are fixed on the table, not to a marked end "
        f"of the object). Trials per group: {groups}."
    )


def _table2_section(events: list[dict], default_object: str) -> str:
    return (
        "## Table II: success rate (%) under condition (1), and condition (2) beside it\n\n"
        f"{table2_markdown(events, default_object)}\n\n"
        "Each cell: the last evaluation of each seed; over several seeds their mean, its 95 % "
        "interval from the t distribution and the number of seeds n. Condition (1) is judged "
        "on the commanded grasp (the detector's error, as the paper defines it); 'as held' "
        "judges where the pads hold the object after the lift, from the simulator. "
        f"{_metrics_sources(events)}"
    )


def efficiency_by_run(events: list[dict]) -> dict[tuple[str, object], dict]:
    """{(method, seed): `metrics.sample_efficiency`} of a log's own events, per run in it."""
    runs: dict[tuple[str, object], list[dict]] = defaultdict(list)
    for event in events:
        if event.get("event") in (COLLECT_EVENT, EVAL_EVENT):
            runs[(str(event.get("method", "proposed")), event.get("seed"))].append(event)
    return {key: sample_efficiency(runs[key]) for key in sorted(runs, key=str)}


def _efficiency_section(events: list[dict]) -> str:
    percent = f"{100 * EFFICIENCY_THRESHOLD:.0f} %"
    lines = [
        "## Sample efficiency: trials until condition (1) reaches " + percent,
        "",
        f"| Method | Seed | trials until cond. 1 first >= {percent} "
        f"| trials from which it stays >= {percent} |",
        "|---|---|---|---|",
    ]
    for (method, seed), found in efficiency_by_run(events).items():
        cells = [_trials(found[FIRST_REACHED]), _trials(found[STAYS_FROM])]
        lines.append(f"| {method} | {seed} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + (
        "\n\nThe trials the evaluated SSD had been trained on (the scenes up to its "
        "checkpoint's, from the collect events); 'never' where no evaluation reached it, or "
        "the last one fell below it."
    )


def _trials(value: int | None) -> str:
    return "never" if value is None else str(value)


def _standalone_section(evaluations: list[dict]) -> str:
    """The standalone `evaluate` commands' results, apart from the run's figures."""
    title = "## Standalone evaluations"
    if not evaluations:
        return f"{title}\n\nNone: every evaluation in `{METRICS_FILE}` is the run's own."
    lines = [
        "| Evaluation | Checkpoint | Seed | SSD iterations | Cond. 1 (%) | Cond. 2 (%) | Trials |",
        "|---|---|---|---|---|---|---|",
    ]
    for e in evaluations:
        rates = [
            f"{100 * e[c]:.1f}" if isinstance(e.get(c), int | float) else "n/a"
            for c in ("cond1", "cond2")
        ]
        cells = [e.get("eval"), e.get("ssd"), e.get("seed"), e.get("ssd_iterations"), *rates]
        lines.append("| " + " | ".join(str(c) for c in [*cells, e.get("trials")]) + " |")
    return (
        f"{title}\n\nMade by `siamgrasp evaluate` on this run directory, not by the run: "
        "they are not seeds of Table II or points of Fig. 4.\n\n" + "\n".join(lines)
    )


def _versions_section(store: RunStore) -> str:
    lines = ["## Versions of the run", "", "| Version | Stage | Seed | Inputs | Content hash |"]
    lines.append("|---|---|---|---|---|")
    for info in store.versions():
        lines.append(
            f"| {info.ref} ({info.kind}) | {info.stage} | {info.seed} | {_inputs(info)} "
            f"| {short_hash(info)} |"
        )
    return "\n".join(lines)


def _inputs(info: VersionInfo) -> str:
    return ", ".join(f"{i['name']}@v{i['version']}" for i in info.inputs) or "none"

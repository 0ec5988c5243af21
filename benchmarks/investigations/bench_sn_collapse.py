"""Whether a run's first SN collapses its embedding, in fp32, in bf16 and with centred inputs.

For each run root given (a `siamgrasp run`): the S its own records hold (how many distinct
values over the successful trials of its last trials version: 1 means the SN maps every
image to one point and S is 1 for every trial, the baseline's loss), and the run's first
`score-sn` stage (pre-training on the pre-samples, then the online update on scene 0's
successes: Algorithm 1's first SN) made again from the run's own pre-samples and first
trials, as recorded (uncentred inputs) in fp32 and in bf16, and with the inputs centred on
the pre-samples' mean image in fp32, side by side: the spread of the pre-samples' embeddings
(per dimension, standard deviation; 0 is a collapse), the distance between the optimum and
sub-optimum pre-samples' centres, the last loss, and what the collapse guard did (`guard`:
the first SN as the pipeline makes it). `pretrain_only` is the same after pre-training alone
from the first initialisation, unguarded; with `--inits K`, `pretrain_distance_per_init` is
the optimum / sub-optimum distance after pre-training alone from each of the guard's first K
initialisations.

    .venv/bin/python -m benchmarks.investigations.bench_sn_collapse NAME=ROOT [...] --out OUT.json
        [--inits K]
"""

import argparse
import dataclasses
import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.common import machine_record
from siamgrasp.artifacts import PRESAMPLES, SN
from siamgrasp.datasets import RunStore, read_trial_table
from siamgrasp.datasets.features import SCORE, SUCCESS
from siamgrasp.datasets.store import KIND_DIRS
from siamgrasp.models.checkpoint import checkpoint_extra
from siamgrasp.models.siamese import load_siamese
from siamgrasp.models.sn_training import embed_images, pretrain_from_inits
from siamgrasp.pipeline.collect import TRIALS
from siamgrasp.pipeline.score import SN_GUARD, load_presample_set, train_sn
from siamgrasp.pipeline.seeding import derive_seed
from siamgrasp.pipeline.threads import pin_process_threads

# Name -> SiameseConfig fields changed from the run's recorded SN config.
VARIANTS = {
    "fp32": {"train_precision": "fp32", "centre_inputs": False},
    "bf16": {"train_precision": "bf16", "centre_inputs": False},
    "fp32_centred": {"train_precision": "fp32", "centre_inputs": True},
}


def recorded_scores(store: RunStore) -> dict:
    table = read_trial_table(store.latest(TRIALS).path)
    S = table[SCORE][table[SUCCESS].astype(bool)]
    return {
        "successes": len(S),
        "distinct_S": len(np.unique(S)),
        "median_S": float(np.median(S)),
    }


def separation_over_inits(store: RunStore, variant: str, inits: int) -> list[float]:
    """Pre-training alone from each of `inits` initialisations (the guard's seeds, unguarded):
    the distance between the optimum and sub-optimum pre-samples' centres after it."""
    recorded = store.versions(SN, kind="checkpoint")[0]
    config = dataclasses.replace(load_siamese(recorded.path)[1], **VARIANTS[variant])
    pre = load_presample_set(store.latest(PRESAMPLES))
    pretrain_seed = derive_seed(recorded.seed, "sn-pretrain")
    distances = []
    for k in range(inits):
        init = [derive_seed(recorded.seed, "sn-init", *([k] if k else []))]
        net = pretrain_from_inits(pre.images, pre.optimal, config, init, pretrain_seed)[0]
        distances.append(spread_of(net, pre, config)["optimum_sub_optimum_distance"])
    return distances


def first_sn(store: RunStore, variant: str, tmp: Path) -> dict:
    """The run's first score-sn stage again as `variant`, in a scratch store holding the
    run's datasets (the run root itself is left as it is)."""
    recorded = store.versions(SN, kind="checkpoint")[0]
    scratch = RunStore(tmp / variant)
    datasets = KIND_DIRS["dataset"]
    shutil.copytree(store.root / datasets, scratch.root / datasets)
    config = dataclasses.replace(load_siamese(recorded.path)[1], **VARIANTS[variant])
    pre = load_presample_set(scratch.latest(PRESAMPLES))
    # Pre-training alone from the first initialisation only: what the guard starts from.
    first_init = [derive_seed(recorded.seed, "sn-init")]
    pretrain_seed = derive_seed(recorded.seed, "sn-pretrain")
    net = pretrain_from_inits(pre.images, pre.optimal, config, first_init, pretrain_seed)[0]
    lines: list[str] = []
    result = train_sn(
        scratch,
        seed=recorded.seed,
        config=config,
        trials=scratch.get(TRIALS, 1),
        presamples=scratch.latest(PRESAMPLES),
        previous=None,
        redo=True,
        log=lines.append,
    )
    return {
        "pretrain_only": spread_of(net, pre, config),
        **spread_of(load_siamese(result.version.path)[0], pre, config),
        "same_as_recorded": result.version.content_hash == recorded.content_hash,
        "guard": checkpoint_extra(result.version.path).get(SN_GUARD, {}),
        "log": [line for line in lines if "SN trained" in line],
    }


def spread_of(net, pre, cfg) -> dict:
    embeddings = embed_images(net, pre.images, cfg)
    spread = embeddings.std(axis=0)
    centres = embeddings[pre.optimal].mean(axis=0) - embeddings[~pre.optimal].mean(axis=0)
    return {
        "embedding_std": [round(float(v), 4) for v in spread],
        "optimum_sub_optimum_distance": round(float(np.linalg.norm(centres)), 4),
        "collapsed": bool(spread.max() < 1e-3),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("runs", nargs="+", help="NAME=ROOT")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument(
        "--inits", type=int, default=1, help="initialisations to pre-train from, per variant"
    )
    args = parser.parse_args()
    pin_process_threads()
    machine = machine_record()
    out: dict = {"machine": machine, "runs": {}}
    for spec in args.runs:
        name, _, root = spec.partition("=")
        store = RunStore(Path(root))
        with tempfile.TemporaryDirectory() as tmp:
            record = {"root": root, "recorded": recorded_scores(store)}
            for variant in VARIANTS:
                record[variant] = first_sn(store, variant, Path(tmp))
                if args.inits > 1:
                    record[variant]["pretrain_distance_per_init"] = separation_over_inits(
                        store, variant, args.inits
                    )
        out["runs"][name] = record
        print(name, record["recorded"], {v: record[v]["collapsed"] for v in VARIANTS}, flush=True)
    machine["load_average_at_end"] = os.getloadavg()
    args.out.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()

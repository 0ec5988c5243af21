"""Where a sweep's runs execute: here in worker processes ("local"), or as Ray tasks ("ray").

A run is a job `(root, config, seed)`; every run is resumable and deterministic, so an
executor only has to run each job to completion, in any order and as often as it takes:
a run interrupted anywhere (a worker killed, a node lost) and run again ends with the hashes
of an uninterrupted one. Results come back in job order, so a sweep's figures do not depend
on the executor or the worker count.

Ray (the optional `siamgrasp[ray]` extra) is imported only by the "ray" executor. Each run is
one task asking for one CPU, or one GPU when the run's device is cuda; a task whose worker
dies is retried (`MAX_RETRIES`). With no address a local Ray instance of `workers` CPUs is
started; with one, the sweep joins that cluster, whose nodes must all see the sweep's root
(a shared filesystem).
"""

import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from siamgrasp.config_checks import one_of, positive
from siamgrasp.datasets.lock import writer_lock
from siamgrasp.errors import ConfigError
from siamgrasp.pipeline.run import run
from siamgrasp.pipeline.run_config import RunConfig
from siamgrasp.pipeline.threads import pin_process_threads

EXECUTORS = ("local", "ray")
MAX_RETRIES = 3  # attempts after a worker dies; each resumes the run where it stopped
# Settings a run needs in every worker, wherever Ray starts it.
WORKER_ENV = ("MUJOCO_GL", "OMP_NUM_THREADS", "HF_HUB_OFFLINE", "HF_DATASETS_CACHE", "PYTHONPATH")

Job = tuple[Path, RunConfig, int]


def run_job(root: Path, config: RunConfig, seed: int) -> list[dict]:
    """One run to completion (resuming whatever an earlier attempt left); its events."""
    pin_process_threads()
    with writer_lock(root, log=lambda _line: None):
        return run(root, config, seed=seed, log=lambda _line: None).events


def run_jobs(
    jobs: Sequence[Job],
    *,
    executor: str = "local",
    workers: int = 1,
    ray_address: str | None = None,
    on_done: Callable[[int, list[dict]], None] = lambda _index, _events: None,
) -> list[list[dict]]:
    """Every job's events, in job order; `on_done(index, events)` as each run finishes."""
    one_of("compare", "executor", executor, EXECUTORS)
    positive("compare", "workers", workers)
    if executor == "ray":
        return _on_ray(jobs, workers, ray_address, on_done)
    if ray_address is not None:
        raise ConfigError("--ray-address needs --executor ray")
    if workers == 1:
        results = []
        for index, job in enumerate(jobs):
            results.append(run_job(*job))
            on_done(index, results[-1])
        return results
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(workers, mp_context=context) as pool:
        futures = [pool.submit(run_job, *job) for job in jobs]
        results = []
        for index, future in enumerate(futures):
            results.append(future.result())
            on_done(index, results[-1])
        return results


def _on_ray(
    jobs: Sequence[Job],
    workers: int,
    address: str | None,
    on_done: Callable[[int, list[dict]], None],
) -> list[list[dict]]:
    try:
        import ray
    except ImportError:
        raise ConfigError("--executor ray needs Ray: pip install 'siamgrasp[ray]'") from None
    env = {name: os.environ[name] for name in WORKER_ENV if name in os.environ}
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(
            address=address,
            num_cpus=None if address else workers,
            include_dashboard=False,
            log_to_driver=False,
            runtime_env={"env_vars": env},
        )
    try:
        task = ray.remote(max_retries=MAX_RETRIES, retry_exceptions=False)(run_job)
        refs = [
            task.options(**_resources(config)).remote(root, config, seed)
            for root, config, seed in jobs
        ]
        index_of = {ref: i for i, ref in enumerate(refs)}
        pending = list(refs)
        while pending:  # in completion order, for the progress bar
            done, pending = ray.wait(pending, num_returns=1)
            on_done(index_of[done[0]], ray.get(done[0]))
        return ray.get(refs)  # in job order (already fetched: no recomputation)
    finally:
        if started_here:
            ray.shutdown()


def _resources(config: RunConfig) -> dict:
    """One core per run (runs pin one torch thread), or one GPU for a cuda run."""
    return {"num_cpus": 1, "num_gpus": 1 if config.device == "cuda" else 0}

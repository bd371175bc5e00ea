"""Archive re-evaluation on Dask distributed (``pip install 'seamteach[batch]'``): one task
per recording, run where the frames are decoded (a worker reads the recording from the
archive folder and writes its path into the results folder: only the summary row travels
back through Dask), on a ``LocalCluster`` of this machine (one single-threaded process per
core) or an existing cluster by its scheduler's address (its workers must see the archive and
results folders at the same paths, e.g. a shared volume)."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from core.archive.results import ResultsFolder, prepare_worker, reteach_into
from core.archive.reteach import find_recordings, settings_key
from core.errors import FormatError
from core.formats.pathfile import load_path
from core.inspect import JointSpec, SpecError, inspect_path

#: a worker process's allocator, set before it starts (glibc reads it once): glibc's own
#: adaptive behaviour kept. Dask's nanny sets a 64 kB trim threshold, which turns off glibc's
#: adaptive mmap threshold: every 1.9 MB frame is then mapped and faulted in afresh (20× the
#: page faults, 10–20 % slower here). These are glibc's dynamic maxima on 64-bit.
WORKER_ENV = {"MALLOC_MMAP_THRESHOLD_": str(32 << 20), "MALLOC_TRIM_THRESHOLD_": str(64 << 20),
              "OMP_NUM_THREADS": "1"}


#: decode threads of a batch task (0: in the worker's own thread, one core per worker)
WORKER_DECODE_THREADS = 0


def local_cluster(workers: int | None = None, *, dashboard: bool = True) -> Any:
    """A ``LocalCluster`` of single-threaded worker processes (default one per core), with
    :data:`WORKER_ENV`; its dashboard on a free loopback port."""
    import dask
    from distributed import LocalCluster

    environ = {f"distributed.nanny.pre-spawn-environ.{k}": v for k, v in WORKER_ENV.items()}
    with dask.config.set(environ):
        return LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                            processes=True, silence_logs=40,
                            dashboard_address="127.0.0.1:0" if dashboard else None)


@dataclass
class BatchRun:
    """What a batch did: recordings found, re-taught now, skipped (done before with the
    same settings), failed, frames decoded now, wall time, the dashboard's address."""

    recordings: int = 0
    taught: int = 0
    skipped: int = 0
    failed: int = 0
    frames: int = 0
    seconds: float = 0.0
    dashboard: str | None = None
    rows: list[dict[str, Any]] = field(default_factory=list)


def dask_problem() -> str | None:
    try:
        import distributed  # noqa: F401
    except ImportError:
        return "the batch needs Dask: pip install 'seamteach[batch]'"
    return None


def judge_rows(results: ResultsFolder, rows: list[dict[str, Any]], spec: JointSpec) -> None:
    """Each taught row's verdict against ``spec`` from its path file (in place): go /
    no-go, the stretches out of window as 'quantity from–to mm' and the reason."""
    for row in rows:
        if row.get("status") != "ok":
            continue
        try:
            path = load_path(results.path_file(str(row["recording"]))).processed()
            v = inspect_path(path, spec=spec).verdict
        except (FormatError, OSError, SpecError) as exc:
            row.update(verdict="", out_of_window="", verdict_reason=f"not judged: {exc}")
            continue
        row.update(verdict="go" if v.go else "no-go", verdict_reason=v.reason,
                   out_of_window="; ".join(f"{w.quantity} {w.from_mm:g}–{w.to_mm:g} mm"
                                           for w in v.stretches))


def run_batch(archive: Path, out: Path, *, overrides: dict[str, str] | None = None,
              scheduler: str | None = None, workers: int | None = None,
              connect_timeout_s: float = 30.0, spec: JointSpec | None = None,
              on_start: Callable[[BatchRun, int], None] | None = None,
              on_row: Callable[[dict[str, Any], BatchRun], None] | None = None) -> BatchRun:
    """Re-teach every recording under ``archive`` into ``out`` (see the module).
    ``on_start(run, todo)`` once the cluster is up; ``on_row(row, run)`` per finished task.
    With ``spec`` the summary carries each recording's verdict against it."""
    problem = dask_problem()
    if problem is not None:
        raise RuntimeError(problem)
    from distributed import Client, as_completed

    overrides = dict(overrides or {})
    archive, out = archive.resolve(), out.resolve()
    results = ResultsFolder(out)
    run = BatchRun()
    relatives = find_recordings(archive)
    run.recordings = len(relatives)
    todo = []
    for rel in relatives:
        if results.done(rel, settings_key(overrides, archive / rel)) is not None:
            run.skipped += 1
        else:
            todo.append(rel)
    t0 = time.perf_counter()
    cluster = None
    if todo:
        if scheduler is None:
            cluster = local_cluster(workers)
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout=connect_timeout_s)
            except OSError as exc:  # no scheduler there
                raise OSError(f"no Dask scheduler at {scheduler}: {exc}") from None
        try:
            run.dashboard = client.dashboard_link
            client.run(prepare_worker)
            if on_start is not None:
                on_start(run, len(todo))
            # a worker is one core (one thread, OpenCV's one too): it decodes its frames
            # itself — a decode pool per worker would put two workers' threads on each core
            futures = [client.submit(reteach_into, str(out), str(archive), rel, overrides,
                                     WORKER_DECODE_THREADS, pure=False,
                                     key=f"reteach-{settings_key(overrides, archive / rel)}"
                                         f"-{i}")
                       for i, rel in enumerate(todo)]
            for future in as_completed(futures):
                try:
                    row = future.result()
                except Exception as exc:  # a worker died: the row says so, the batch goes on
                    i = futures.index(future)
                    row = {"recording": todo[i], "status": "error",
                           "reason": f"the task failed: {type(exc).__name__}: {exc}"}
                    results.store_row(row)
                run.taught += row.get("status") == "ok"
                run.failed += row.get("status") != "ok"
                run.frames += int(row.get("frames") or 0)
                if on_row is not None:
                    on_row(row, run)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    elif on_start is not None:
        on_start(run, 0)
    run.seconds = time.perf_counter() - t0
    run.rows = results.rows()
    if spec is not None:
        judge_rows(results, run.rows, spec)
    results.write_summary(run.rows, overrides)
    return run

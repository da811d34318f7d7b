# Copyright 2026 cg-mrac developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Run study cases in batches: local processes (default) or a Dask cluster, resumable.

Cases are grouped into batches (same duration and law, so the kernel takes its fast paths); a
batch adds the baseline-only and nominal runs its cases are compared with, runs through
``study_kernel.run_batch`` and returns one results row per case. Each finished batch is written at
once to ``<out>/parts/<batch id>.parquet``; a rerun with the same output directory reads the parts
and runs only the cases not found there, so an interrupted study resumes where it stopped.
"""
from __future__ import annotations

from concurrent.futures import as_completed, ProcessPoolExecutor
import hashlib
import math
import os
from pathlib import Path
import time
from typing import Any, Callable, Iterable, Sequence

from cg_analysis.study_cases import Case, unique
from cg_analysis.study_kernel import run_batch
from cg_analysis.study_metrics import case_metrics, Thresholds

__all__ = ['SCHEDULER_TIMEOUT_S', 'SchedulerUnreachable', 'connect_scheduler', 'make_batches',
           'read_results', 'run_case_batch', 'run_study', 'write_table']

#: How long to try to reach a Dask scheduler before giving up (s).
SCHEDULER_TIMEOUT_S = 5.0


class SchedulerUnreachable(ConnectionError):
    """The Dask scheduler given with ``--scheduler`` cannot be reached (or the address is bad)."""


def connect_scheduler(address: str, timeout_s: float = SCHEDULER_TIMEOUT_S):
    """
    Return a ``distributed.Client`` connected to ``address``, or raise SchedulerUnreachable.

    Fails within ``timeout_s`` (instead of Dask's 30 s default) with one line naming the address.
    """
    from distributed import Client
    try:
        return Client(address, timeout=timeout_s)
    except ValueError as err:  # a malformed address: no port, unknown scheme
        raise SchedulerUnreachable(f'bad Dask scheduler address {address!r}: {err}') from None
    except (OSError, TimeoutError) as err:
        raise SchedulerUnreachable(f'cannot reach the Dask scheduler at {address} within '
                                   f'{timeout_s:g} s ({err})') from None


def run_case_batch(cases: Sequence[Case], thresholds: Thresholds = Thresholds(),
                   chunk_steps: int = 2000) -> list[dict[str, Any]]:
    """Run ``cases`` (same duration) in one kernel batch and return their result rows."""
    scenarios, index = [], {}

    def add(key, sc) -> int:
        if key not in index:
            index[key] = len(scenarios)
            scenarios.append(sc)
        return index[key]

    refs = []
    for c in cases:
        n = add(('nominal', c.amplitude_rad, c.period_s, c.profile), c.nominal())
        b = add(('baseline', c.amplitude_rad, c.period_s, c.profile, c.cg, c.noise, c.seed),
                c.baseline())
        refs.append((n, b))
    first = len(scenarios)
    scenarios += [c.scenario() for c in cases]
    nominal_index = [index[('nominal', sc.reference.amplitude_rad, sc.reference.period_s,
                            sc.reference.profile)]
                     if i < first else refs[i - first][0] for i, sc in enumerate(scenarios)]
    baseline_index = [-1] * first + [b for _, b in refs]
    res = run_batch(scenarios, window_s=cases[0].period_s / 2, nominal_index=nominal_index,
                    baseline_index=baseline_index, chunk_steps=chunk_steps)
    return [case_metrics(res, first + j, refs[j][1], c, thresholds)
            for j, c in enumerate(cases)]


def make_batches(cases: Iterable[Case], batch_size: int) -> list[list[Case]]:
    """Group by (duration, period, law) and cut into batches of at most ``batch_size``."""
    groups: dict[tuple, list[Case]] = {}
    for c in cases:
        groups.setdefault((c.duration_s, c.period_s, c.law), []).append(c)
    out = []
    for members in groups.values():
        for i in range(0, len(members), batch_size):
            out.append(members[i:i + batch_size])
    return out


def _batch_id(batch: Sequence[Case]) -> str:
    return hashlib.sha1(''.join(sorted(c.case_id for c in batch)).encode()).hexdigest()[:16]


def write_table(rows: list[dict[str, Any]], path: Path) -> None:
    """Write rows as Parquet (``.parquet``) or CSV (``.csv``), atomically (temp file + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + '.tmp')
    if path.suffix == '.csv':
        import csv
        cols = list(rows[0]) if rows else []
        with open(tmp, 'w', newline='') as fh:
            writer = csv.DictWriter(fh, fieldnames=cols)
            writer.writeheader()
            writer.writerows(rows)
    else:
        import pyarrow as pa
        import pyarrow.parquet as pq
        pq.write_table(pa.Table.from_pylist(rows), tmp)
    os.replace(tmp, path)


def read_results(out_dir: Path) -> list[dict[str, Any]]:
    """All rows saved under ``out_dir/parts`` (the finished batches), first copy of each case."""
    import pyarrow.parquet as pq
    rows: dict[str, dict[str, Any]] = {}
    for part in sorted(Path(out_dir, 'parts').glob('*.parquet')):
        for row in pq.read_table(part).to_pylist():
            rows.setdefault(row['case_id'], row)
    return list(rows.values())


def _default_jobs() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def run_study(cases: Sequence[Case], out_dir: Path, *, jobs: int | None = None,
              scheduler: str | None = None, batch_size: int = 256,
              thresholds: Thresholds = Thresholds(), progress: bool = True,
              log: Callable[[str], None] = print,
              scheduler_timeout_s: float = SCHEDULER_TIMEOUT_S) -> list[dict[str, Any]]:
    """
    Run every case not yet in ``out_dir`` and return all rows (old and new), in case order.

    Parameters
    ----------
    cases
        The study's cases (duplicates are run once).
    out_dir
        Folder of the per-batch result files; cases found there are not run again.
    jobs
        Local worker processes (default: the cores this process may use); 1 runs in-process.
    scheduler
        Address of a Dask distributed scheduler (``tcp://host:8786``); when given, the
        batches run on that cluster instead of local processes.
    batch_size
        Cases per kernel batch (the kernel's rate grows with it up to a few hundred).
    thresholds
        The bounds that classify a run (unstable, pinned, drifting, converged).
    progress
        Show a tqdm progress bar.
    log
        Where progress lines go.
    scheduler_timeout_s
        How long to try to reach ``scheduler`` (s); SchedulerUnreachable after that.

    """
    out_dir = Path(out_dir)
    cases = unique(cases)
    done = {r['case_id']: r for r in read_results(out_dir)}
    todo = [c for c in cases if c.case_id not in done]
    if done:
        log(f'study: {len(cases) - len(todo)} of {len(cases)} cases already in {out_dir}, '
            f'{len(todo)} to run')
    jobs = _default_jobs() if jobs is None else max(1, int(jobs))
    if todo:
        # Connect before any work: an unreachable scheduler is one line within seconds.
        client = None if scheduler is None else connect_scheduler(scheduler, scheduler_timeout_s)
        workers = jobs if scheduler is None else 4
        size = max(16, min(batch_size, math.ceil(len(todo) / workers)))
        batches = make_batches(todo, size)
        total = sum(len(b) * round(b[0].duration_s / 0.001) for b in batches)
        bar = _progress_bar(total, progress)
        t0 = time.perf_counter()
        try:
            for batch, rows in _execute(batches, jobs, client, thresholds):
                write_table(rows, out_dir / 'parts' / f'{_batch_id(batch)}.parquet')
                for r in rows:
                    done[r['case_id']] = r
                bar.update(len(batch) * round(batch[0].duration_s / 0.001))
        finally:
            if client is not None:
                client.close()
        bar.close()
        log(f'study: ran {len(todo)} cases in {time.perf_counter() - t0:.1f} s '
            f'({"dask " + scheduler if scheduler else f"{jobs} local process(es)"})')
    return [done[c.case_id] for c in cases]


def _progress_bar(total: int, enabled: bool):
    from tqdm import tqdm
    return tqdm(total=total, unit='step', unit_scale=True, disable=not enabled,
                desc='scenario-steps', smoothing=0.1)


def _execute(batches: list[list[Case]], jobs: int, client: Any, thresholds: Thresholds):
    """Yield (batch, rows) as batches finish (on the Dask ``client`` if given)."""
    if client is not None:
        from distributed import as_completed as dask_completed
        futures = {client.submit(run_case_batch, b, thresholds, pure=False): i
                   for i, b in enumerate(batches)}
        for fut in dask_completed(futures):
            yield batches[futures[fut]], fut.result()
        return
    if jobs == 1 or len(batches) == 1:
        for b in batches:
            yield b, run_case_batch(b, thresholds)
        return
    with ProcessPoolExecutor(max_workers=min(jobs, len(batches))) as pool:
        futures = {pool.submit(run_case_batch, b, thresholds): i for i, b in enumerate(batches)}
        for fut in as_completed(futures):
            yield batches[futures[fut]], fut.result()

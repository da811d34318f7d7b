"""Run the real node graph through the ``supervisor`` and read back what the plant reported.

The plant logs one line ``summary: step=..., steps_per_s=..., latency_p99_us=...`` at shutdown
(``cg_plant.plant_node``); the supervisor writes it to ``<log_dir>/plant.log``. While the graph
runs, ``GraphRun.pids`` maps node name -> pid (from the supervisor's "started ..." lines), so a
caller can sample each node's RSS.
"""
from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional, Sequence

from benchlib import ros_env

__all__ = ['GraphRun', 'parse_summary', 'run_graph_bench']

_STARTED = re.compile(r'started (\w+) \(pid (\d+)\)')


def parse_summary(text: str) -> dict[str, object]:
    """Key/values of the last ``summary:`` line in a plant log (numbers as float)."""
    lines = [ln for ln in text.splitlines() if 'summary:' in ln]
    if not lines:
        return {}
    out: dict[str, object] = {}
    for item in lines[-1].split('summary:', 1)[1].split(','):
        key, sep, value = item.strip().partition('=')
        if not sep:
            continue
        try:
            out[key] = float(value)
        except ValueError:
            out[key] = value
    return out


@dataclass
class GraphRun:
    """Outcome of one supervisor run."""

    code: int
    wall_s: float
    log_dir: Path
    summary: dict[str, object]
    pids: dict[str, int] = field(default_factory=dict)
    stderr: str = ''


def run_graph_bench(*, scenario: str = 'fig3_aft', mode: str = 'lockstep', duration_s: float,
                    sets: Sequence[str] = (), record: Optional[Path] = None,
                    timeout_s: float = 600.0, log_dir: Optional[Path] = None,
                    on_running: Optional[Callable[[dict[str, int]], None]] = None,
                    poll_s: float = 1.0, extra_env: Optional[dict] = None) -> GraphRun:
    """Run one scenario through ``python -m cg_bringup.supervisor`` and wait for it.

    Parameters
    ----------
    scenario, mode, duration_s, sets, record : as the supervisor's command line.
    timeout_s : wall-time limit (s), passed on as ``--timeout-s``.
    log_dir : node logs; default a fresh temp directory.
    on_running : called every ``poll_s`` seconds with node name -> pid while the graph runs.
    extra_env : environment additions (e.g. ``CG_MRAC_EXECUTOR``).
    """
    log_dir = Path(log_dir or tempfile.mkdtemp(prefix='cg_bench_graph_'))
    env = ros_env()
    env.update(extra_env or {})
    cmd = [sys.executable, '-m', 'cg_bringup.supervisor', '--scenario', scenario,
           '--mode', mode, '--duration-s', str(duration_s), '--log-dir', str(log_dir),
           '--timeout-s', str(timeout_s)]
    for item in sets:
        cmd += ['--set', item]
    if record is not None:
        if record.exists():
            shutil.rmtree(record)
        cmd += ['--record', str(record)]
    pids: dict[str, int] = {}
    err_lines: list[str] = []
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)

    def read_err() -> None:
        for line in proc.stderr:
            err_lines.append(line)
            m = _STARTED.search(line)
            if m:
                pids[m.group(1)] = int(m.group(2))

    reader = threading.Thread(target=read_err, daemon=True)
    reader.start()
    try:
        while proc.poll() is None:
            if on_running is not None and pids:
                on_running(dict(pids))
            try:
                proc.wait(timeout=poll_s)
            except subprocess.TimeoutExpired:
                pass
            if time.monotonic() - t0 > timeout_s + 30:
                proc.send_signal(signal.SIGINT)
                proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    reader.join(timeout=5)
    wall = time.monotonic() - t0
    plant_log = log_dir / 'plant.log'
    text = plant_log.read_text(errors='replace') if plant_log.is_file() else ''
    return GraphRun(proc.returncode, wall, log_dir, parse_summary(text), pids,
                    ''.join(err_lines))


def cleanup(run: GraphRun) -> None:
    """Remove the run's log directory."""
    if run.log_dir.is_dir() and str(run.log_dir).startswith(tempfile.gettempdir()):
        shutil.rmtree(run.log_dir, ignore_errors=True)


if __name__ == '__main__':  # pragma: no cover - manual use
    r = run_graph_bench(duration_s=float(os.environ.get('D', '5')))
    print(r.code, r.wall_s, r.summary)

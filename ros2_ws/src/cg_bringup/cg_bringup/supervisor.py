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
Process supervisor for the pip path (no ``ros2 launch``): runs the graph of ``graph.py``.

Usage::

    supervisor [--params FILE] [--scenario NAME] [--set node.key=value ...] [--no-mrac]
               [--mode lockstep|realtime] [--duration-s S] [--record BAG_DIR] [--log-dir DIR]

Each node runs as its own OS process (own process group) with the one merged parameter file,
its output in ``<log-dir>/<node>.log``. SIGINT/SIGTERM are forwarded to every node. The graph
stops when the plant ends the run; the exit code is the plant's (0: run complete, 3: baseline
lost, 4: graph incomplete), 1 if another node died unexpectedly, 124 on the wall-time limit,
128 + signal number when interrupted. With ``--record`` the recorder starts first, must report
ready, and is stopped last.
"""
from __future__ import annotations

import argparse
import importlib.util
import os
from pathlib import Path
import signal
import subprocess
import sys
import time
from typing import Any, Mapping

from cg_bringup.graph import (build_params, graph_nodes, node_command, NodeSpec, RECORDER,
                              write_params)
from cg_plant.errors import ParameterError
from cg_plant.interfaces import NODE_NAMES

__all__ = ['EXIT_NODE_DIED', 'EXIT_TIMEOUT', 'Supervisor', 'main']

EXIT_NODE_DIED = 1
EXIT_TIMEOUT = 124
STOP_GRACE_S = 5.0
RECORDER_READY_TIMEOUT_S = 60.0
RECORDER_DRAIN_S = 1.0


def _default_log_dir() -> Path:
    root = os.environ.get('ROS_LOG_DIR') or os.path.join(
        os.environ.get('ROS_HOME', os.path.expanduser('~/.ros')), 'log')
    return Path(root) / time.strftime('cg_mrac_%Y%m%d-%H%M%S') / str(os.getpid())


class Supervisor:
    """
    Start, watch and stop the node processes of one run.

    Parameters
    ----------
    params : mapping
        Every node's parameters (``graph.build_params``); written to ``<log_dir>/params.yaml``.
    record : path, optional
        Bag directory for the recorder.
    log_dir : path, optional
        Where node logs and the parameter file go; default under ROS_LOG_DIR.
    timeout_s : float, optional
        Wall-time limit of the whole run; default 60 s + 20 ms per simulated step.

    """

    def __init__(self, params: Mapping[str, Any], *, record: Path | None = None,
                 log_dir: Path | None = None, timeout_s: float | None = None) -> None:
        self.params = params
        self.record = Path(record) if record is not None else None
        self.log_dir = Path(log_dir) if log_dir is not None else _default_log_dir()
        plant = params[NODE_NAMES['plant']]['ros__parameters']
        if timeout_s is None:
            n_steps = float(plant.get('duration_s', 200.0)) / float(plant.get('dt_s', 0.001))
            timeout_s = 60.0 + 0.02 * n_steps
        self.timeout_s = float(timeout_s)
        self.procs: dict[str, subprocess.Popen] = {}
        self._logs: list[Any] = []
        self._signal: int | None = None

    def log(self, text: str) -> None:
        """One line of supervisor output on stderr."""
        print(f'[supervisor] {text}', file=sys.stderr, flush=True)

    def _start(self, spec: NodeSpec, params_file: Path,
               extra: Mapping[str, Any] | None = None) -> subprocess.Popen:
        cmd = node_command(spec, params_file, extra)
        out = open(self.log_dir / f'{spec.name}.log', 'w', encoding='utf-8')
        self._logs.append(out)
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True)
        self.procs[spec.name] = proc
        self.log(f'started {spec.name} (pid {proc.pid}): {" ".join(cmd)}')
        return proc

    def _on_signal(self, signum: int, _frame: Any) -> None:
        self._signal = signum

    def run(self) -> int:
        """Run the graph to its end; return the exit code (see module docstring)."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        params = dict(self.params)
        if self.record is not None:
            plant = dict(params[NODE_NAMES['plant']]['ros__parameters'])
            waits = [n for n in str(plant.get('wait_for', '')).split(',') if n.strip()]
            plant['wait_for'] = ','.join(waits + [RECORDER.name])
            params[NODE_NAMES['plant']] = {'ros__parameters': plant}
        params_file = write_params(params, self.log_dir / 'params.yaml')
        self.log(f'parameters {params_file}, logs {self.log_dir}')
        old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            if self.record is not None:
                code = self._start_recorder(params_file)
                if code is not None:
                    return code
            for spec in graph_nodes(params):
                self._start(spec, params_file)
            return self._watch()
        finally:
            self._stop_all()
            for s, handler in old.items():
                signal.signal(s, handler)
            for out in self._logs:
                out.close()
            self._report_tail()

    def _start_recorder(self, params_file: Path) -> int | None:
        if importlib.util.find_spec('cg_bringup.recorder_node') is None:
            self.log('--record needs the recorder (cg_bringup/recorder_node.py, issue 4), '
                     'which is not installed yet')
            return 2
        from cg_bringup.recorder_ready import wait_until_ready

        self.record.parent.mkdir(parents=True, exist_ok=True)
        # Lock-step: the recorder logs receive times on the simulation clock (issue 4).
        lockstep = self.params[NODE_NAMES['plant']]['ros__parameters'].get('mode') != 'realtime'
        proc = self._start(RECORDER, params_file, {'output_dir': str(self.record),
                                                   'use_sim_time': lockstep})
        if not wait_until_ready(lambda: proc.poll() is None, RECORDER_READY_TIMEOUT_S):
            self.log(f'recorder not ready within {RECORDER_READY_TIMEOUT_S} s '
                     f'(exit code {proc.poll()}); see {self.log_dir / "recorder.log"}')
            return EXIT_NODE_DIED
        self.log('recorder ready')
        return None

    def _watch(self) -> int:
        plant = NODE_NAMES['plant']
        deadline = time.monotonic() + self.timeout_s
        while True:
            if self._signal is not None:
                self.log(f'signal {signal.Signals(self._signal).name}: stopping the graph')
                return 128 + self._signal
            code = self.procs[plant].poll()
            if code is not None:
                self.log(f'plant ended with exit code {code}')
                return code
            for name, proc in self.procs.items():
                if name != plant and proc.poll() is not None:
                    self.log(f'{name} died unexpectedly (exit code {proc.returncode}); '
                             f'see {self.log_dir / (name + ".log")}')
                    return EXIT_NODE_DIED
            if time.monotonic() > deadline:
                self.log(f'wall-time limit {self.timeout_s:.0f} s reached: stopping the graph')
                return EXIT_TIMEOUT
            time.sleep(0.05)

    def _stop(self, names: list[str]) -> None:
        running = [n for n in names if self.procs[n].poll() is None]
        for name in running:
            self.procs[name].send_signal(signal.SIGINT)
        end = time.monotonic() + STOP_GRACE_S
        for name in running:
            try:
                self.procs[name].wait(timeout=max(0.0, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                self.log(f'{name} did not stop within {STOP_GRACE_S} s: killing it')
                self.procs[name].kill()
                self.procs[name].wait()

    def _stop_all(self) -> None:
        others = [n for n in self.procs if n != RECORDER.name]
        self._stop(others)
        if RECORDER.name in self.procs:
            time.sleep(RECORDER_DRAIN_S)
            self._stop([RECORDER.name])

    def _report_tail(self) -> None:
        path = self.log_dir / f'{NODE_NAMES["plant"]}.log'
        if path.is_file():
            for line in path.read_text(encoding='utf-8', errors='replace').splitlines():
                if 'summary:' in line or 'ERROR' in line or 'run complete' in line:
                    self.log(f'plant: {line.strip()}')


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='supervisor', description=__doc__.split('\n\n')[0])
    p.add_argument('--params', type=Path, help='ROS parameter file (default: the installed '
                   'cg_bringup/config/cg_mrac.yaml)')
    p.add_argument('--scenario', help='named scenario (cg_bringup.scenario.SCENARIOS) laid '
                   'over the parameter file')
    p.add_argument('--set', dest='sets', action='append', default=[], metavar='NODE.KEY=VALUE',
                   help='parameter override, e.g. mrac.gamma_z=2.0 (repeatable)')
    p.add_argument('--no-mrac', action='store_true', help='baseline alone (no MRAC node)')
    p.add_argument('--mode', choices=('lockstep', 'realtime'), help='time mode')
    p.add_argument('--duration-s', type=float, help='run length in simulation time (s)')
    p.add_argument('--record', type=Path, metavar='BAG_DIR', help='record a bag there')
    p.add_argument('--log-dir', type=Path, help='node logs and the merged parameter file')
    p.add_argument('--timeout-s', type=float, help='wall-time limit of the run (s)')
    return p


def main(argv: list[str] | None = None) -> None:
    """Entry point ``supervisor``."""
    args = _parser().parse_args(argv)
    try:
        params = build_params(params_file=args.params, scenario=args.scenario, sets=args.sets,
                              mode=args.mode, duration_s=args.duration_s,
                              mrac=False if args.no_mrac else None)
        sup = Supervisor(params, record=args.record, log_dir=args.log_dir,
                         timeout_s=args.timeout_s)
    except (ParameterError, FileNotFoundError, ValueError) as err:
        print(f'supervisor: {err}', file=sys.stderr)
        raise SystemExit(2) from None
    try:
        code = sup.run()
    except FileNotFoundError as err:
        print(f'supervisor: {err}', file=sys.stderr)
        code = 2
    raise SystemExit(code)


if __name__ == '__main__':
    main()

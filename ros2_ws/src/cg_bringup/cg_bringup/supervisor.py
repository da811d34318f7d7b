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
               [--no-reference] [--mode lockstep|realtime] [--duration-s S] [--record BAG_DIR]
               [--log-dir DIR] [--timeout-s S] [--domain auto|N] [--domain-range LO-HI]

Each node runs as its own OS process (own process group) with the one merged parameter file and
a run id of its own run (``run_id``), its output in ``<log-dir>/<node>.log``. Before anything
starts, the domain is checked for another cg-mrac graph (refused: exit 5). A node's exit is
handled by its policy in ``graph.NODES`` (``on_exit``), as launch's ``respawn``: the MRAC and the
reference are started again (``respawn_delay_s``, at most ``max_respawns`` times), the baseline's
exit ends the run with exit 3, the plant's exit code is the run's. The children get SIGTERM when
the supervisor dies, even by SIGKILL (PR_SET_PDEATHSIG), so nothing is left behind. SIGINT /
SIGTERM are forwarded to every node. With ``--record`` the recorder starts first, must report
ready, and is stopped last; a recording that ended uncleanly is reindexed.

Exit codes (``cg_common.exit_codes``, docs/faults.md): 0 run complete, 1 a node died whose loss
ends the run (recorder, or respawns used up), 2 bad parameters, 3 baseline lost, 4 graph
incomplete, 5 another graph on the domain, 6 the recorder's disk is full, 7 the recorder could
not write, 8 ``--domain auto`` found no free domain, 124 wall-time limit, 128 + signal number
when interrupted.

Over 400 lines: one process supervisor: start, watch, respawn and stop the graph.
"""
from __future__ import annotations

import argparse
import ctypes
import json
import os
from pathlib import Path
import shlex
import signal
import subprocess
import sys
import time
from typing import Any, Iterable, Mapping

from cg_bringup.domain import (claim_domain_id, domain_id, domain_range, GHOST_GRACE_S,
                               NoFreeDomain)
from cg_bringup.graph import (build_params, END_RUN, find_share_file, graph_nodes, node_command,
                              NODE_PARAMETERS, NodeSpec, RECORDER, RESPAWN, write_params)
from cg_common.cli import OneLineParser
from cg_common.entry import STACKS_SIGNAL
from cg_common.errors import ParameterError
from cg_common.exit_codes import (EXIT_BAD_PARAMETERS, EXIT_DISK_FULL, EXIT_NO_FREE_DOMAIN,
                                  EXIT_NODE_DIED, EXIT_OTHER_GRAPH, EXIT_TIMEOUT,
                                  EXIT_WRITE_ERROR)
from cg_common.interfaces import NODE_NAMES
from cg_common.run_source import new_run_id
from cg_sim.scenario import Scenario

__all__ = ['EXIT_NODE_DIED', 'EXIT_TIMEOUT', 'Supervisor', 'check_domain', 'main',
           'node_environment', 'run_graph', 'with_run_id']

STOP_GRACE_S = 5.0
#: How long a node that did not stop gets to print its stacks (``STACKS_SIGNAL``) before SIGKILL.
STACKS_WAIT_S = 0.5
RECORDER_READY_TIMEOUT_S = 60.0
RECORDER_DRAIN_S = 1.0
#: A node's own verdict that the supervisor passes on instead of the policy's exit code, and what
#: it means for the run (a respawn would meet the same verdict).
_PASSED_ON = {EXIT_BAD_PARAMETERS: 'its parameters were refused: a respawn would be refused too',
              EXIT_OTHER_GRAPH: 'another cg-mrac graph is on the domain',
              EXIT_DISK_FULL: "the recorder's disk is full",
              EXIT_WRITE_ERROR: 'the recorder could not write'}
_PROFILE_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
_PR_SET_PDEATHSIG = 1


def _default_log_dir() -> Path:
    root = os.environ.get('ROS_LOG_DIR') or os.path.join(
        os.environ.get('ROS_HOME', os.path.expanduser('~/.ros')), 'log')
    return Path(root) / time.strftime('cg_mrac_%Y%m%d-%H%M%S') / str(os.getpid())


def _die_with_parent(parent: int):
    """Return a preexec_fn: the child gets SIGTERM when ``parent`` dies (Linux prctl)."""
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):  # not Linux: no lifeline, the stop path still works
        return None

    def preexec() -> None:
        prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        if os.getppid() != parent:  # the supervisor died before prctl took effect
            os.kill(os.getpid(), signal.SIGTERM)
    return preexec


def node_environment(base: Mapping[str, str] | None = None) -> dict[str, str]:
    """
    Return the environment of the graph's node processes.

    The graph's Fast DDS profile (``config/fastdds_graph.xml``: a 4 s participant lease, so a
    killed node leaves the graph's view within seconds) unless a profile is set already.
    """
    env = dict(os.environ if base is None else base)
    if not any(env.get(v) for v in _PROFILE_VARS):
        profile = find_share_file('fastdds_graph.xml')
        if profile is not None:
            env.update({v: str(profile) for v in _PROFILE_VARS})
    return env


def check_domain(env: Mapping[str, str]) -> dict:
    """
    Look at the domain of ``env`` (a child process looks): ``cg_bringup.domain.find_graph``.

    ``{'graph': [what of another cg-mrac graph is there], 'recorder': a recorder is there}``.
    """
    out = subprocess.run([sys.executable, '-m', 'cg_bringup.domain', '--check'],
                         env=dict(env), capture_output=True, text=True,
                         timeout=30 + GHOST_GRACE_S)
    if out.returncode != 0:
        raise RuntimeError(f'domain check failed (exit code {out.returncode}): '
                           f'{out.stderr.strip().splitlines()[-1:] or ""}')
    return json.loads(out.stdout.strip().splitlines()[-1])


class Supervisor:
    """
    Start, watch and stop the node processes of one run.

    Parameters
    ----------
    params : mapping
        Every node's parameters (``graph.build_params``); written to ``<log_dir>/params.yaml``
        with this run's ``run_id``.
    record : path, optional
        Bag directory for the recorder.
    log_dir : path, optional
        Where node logs and the parameter file go; default under ROS_LOG_DIR.
    timeout_s : float, optional
        Wall-time limit of the whole run (> 0); default 60 s + 20 ms per simulated step.
    check_domain : bool
        Look for another cg-mrac graph on the domain before starting (exit code 5 if found).

    """

    def __init__(self, params: Mapping[str, Any], *, record: Path | None = None,
                 log_dir: Path | None = None, timeout_s: float | None = None,
                 check_domain: bool = True) -> None:
        self.record = Path(record) if record is not None else None
        self.log_dir = Path(log_dir) if log_dir is not None else _default_log_dir()
        plant = params[NODE_NAMES['plant']]['ros__parameters']
        run_id = plant.get('run_id') or new_run_id()
        self.params = with_run_id(params, run_id)
        self.run_id = run_id
        if timeout_s is None:
            n_steps = float(plant.get('duration_s', 200.0)) / float(plant.get('dt_s', 0.001))
            timeout_s = 60.0 + 0.02 * n_steps
        if not timeout_s > 0:
            raise ParameterError(f'timeout_s must be > 0; found {timeout_s!r}')
        self.timeout_s = float(timeout_s)
        self.check_domain = check_domain
        self.procs: dict[str, subprocess.Popen] = {}
        self.specs: dict[str, NodeSpec] = {}
        self.respawns: dict[str, int] = {}
        self.exit_codes: dict[str, list[int]] = {}
        self._due: dict[str, float] = {}  # node -> wall time of its respawn
        self._logs: list[Any] = []
        self._signal: int | None = None
        self._env = node_environment()
        self._params_file: Path | None = None

    def log(self, text: str) -> None:
        """One line of supervisor output on stderr."""
        print(f'[supervisor] {text}', file=sys.stderr, flush=True)

    def log_path(self, name: str) -> Path:
        """Where node ``name``'s output goes (a respawned process gets ``name.N.log``)."""
        n = self.respawns.get(name, 0)
        return self.log_dir / (f'{name}.log' if n == 0 else f'{name}.{n}.log')

    def _start(self, spec: NodeSpec, extra: Mapping[str, Any] | None = None) -> subprocess.Popen:
        cmd = node_command(spec, self._params_file, extra)
        out = open(self.log_path(spec.name), 'w', encoding='utf-8')
        self._logs.append(out)
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=self._env,
                                start_new_session=True, preexec_fn=_die_with_parent(os.getpid()))
        self.procs[spec.name] = proc
        self.specs[spec.name] = spec
        self.log(f'started {spec.name} (pid {proc.pid}): {shlex.join(cmd)}')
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
        self._params_file = write_params(params, self.log_dir / 'params.yaml')
        self.log(f'run {self.run_id} on ROS_DOMAIN_ID={domain_id()}: parameters '
                 f'{self._params_file}, logs {self.log_dir}')
        old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            if self.check_domain:
                found = check_domain(self._env)
                if found['graph']:
                    self.log(f'another cg-mrac graph is on ROS_DOMAIN_ID={domain_id()} '
                             f'({"; ".join(found["graph"])}): not starting. Stop it, or run on '
                             'another domain (--domain auto, or ROS_DOMAIN_ID=N)')
                    return EXIT_OTHER_GRAPH
                if found['recorder'] and self.record is not None:
                    self.log(f'a recorder is on ROS_DOMAIN_ID={domain_id()} already (started by '
                             'hand?): --record would start a second node /recorder. Not '
                             'starting: drop --record to have the plant wait for the recorder '
                             'there, or stop it')
                    return EXIT_BAD_PARAMETERS
                if found['recorder']:
                    self.log('a recorder started by hand is on the domain: the plant waits for '
                             'it before step 0, and it records this run')
            if self.record is not None:
                code = self._start_recorder()
                if code is not None:
                    return code
            for spec in graph_nodes(params):
                self._start(spec)
            return self._watch()
        finally:
            self._stop_all()
            for s, handler in old.items():
                signal.signal(s, handler)
            for out in self._logs:
                out.close()
            self._finish_recording()
            self._report_tail()

    def _start_recorder(self) -> int | None:
        from cg_recording.recorder_ready import wait_until_ready

        self.record.parent.mkdir(parents=True, exist_ok=True)
        # Lock-step: the recorder logs receive times on the simulation clock.
        lockstep = self.params[NODE_NAMES['plant']]['ros__parameters'].get('mode') != 'realtime'
        proc = self._start(RECORDER, {'output_dir': str(self.record), 'use_sim_time': lockstep})
        if not wait_until_ready(lambda: proc.poll() is None, RECORDER_READY_TIMEOUT_S):
            self.log(f'recorder not ready within {RECORDER_READY_TIMEOUT_S} s '
                     f'(exit code {proc.poll()}); see {self.log_path(RECORDER.name)}')
            return EXIT_NODE_DIED
        self.log('recorder ready')
        return None

    def _watch(self) -> int:
        deadline = time.monotonic() + self.timeout_s
        while True:
            if self._signal is not None:
                self.log(f'signal {signal.Signals(self._signal).name}: stopping the graph')
                return 128 + self._signal
            for name, proc in list(self.procs.items()):
                if name in self._due or proc.poll() is None:
                    continue
                code = self._on_exit(self.specs[name], proc.returncode)
                if code is not None:
                    return code
            now = time.monotonic()
            for name, when in list(self._due.items()):
                if now >= when:
                    del self._due[name]
                    self._start(self.specs[name])
            if now > deadline:
                self.log(f'wall-time limit {self.timeout_s:.0f} s reached: stopping the graph')
                return EXIT_TIMEOUT
            time.sleep(0.05)

    def _on_exit(self, spec: NodeSpec, code: int) -> int | None:
        """Apply ``spec.on_exit`` to a node that ended with ``code``; the run's code or None."""
        self.exit_codes.setdefault(spec.name, []).append(code)
        log = self.log_path(spec.name)
        if spec.on_exit == END_RUN:
            self.log(f'{spec.name} ended with exit code {code}')
            return code if code >= 0 else EXIT_NODE_DIED
        if spec.on_exit == RESPAWN and code != EXIT_BAD_PARAMETERS:
            used = self.respawns.get(spec.name, 0)
            if used < spec.max_respawns:
                self.respawns[spec.name] = used + 1
                self._due[spec.name] = time.monotonic() + spec.respawn_delay_s
                self.log(f'{spec.name} died (exit code {code}; see {log}): respawning in '
                         f'{spec.respawn_delay_s:g} s ({used + 1} of {spec.max_respawns})')
                return None
            del self.procs[spec.name]
            if spec.exhausted_code == 0:
                self.log(f'{spec.name} died (exit code {code}; see {log}) and was respawned '
                         f'{used} times already: the run goes on without it')
                return None
            self.log(f'{spec.name} died (exit code {code}; see {log}) and was respawned '
                     f'{used} times already: stopping the run')
            return spec.exhausted_code
        if code in _PASSED_ON:
            # The node's own verdict (bad parameters, ...): not the policy's reasons (e.g. the
            # MRAC's "the plant flies on u_bl alone meanwhile", which no longer holds).
            self.log(f'{spec.name} died (exit code {code}: {_PASSED_ON[code]}; see {log}): '
                     f'stopping the run (exit code {code})')
            return code
        self.log(f'{spec.name} died (exit code {code}; see {log}): stopping the run '
                 f'(exit code {spec.exit_code}: {spec.why or "its loss ends the run"})')
        return spec.exit_code

    def _stop(self, names: list[str]) -> None:
        running = [n for n in names if n in self.procs and self.procs[n].poll() is None]
        for name in running:
            self.procs[name].send_signal(signal.SIGINT)
        end = time.monotonic() + STOP_GRACE_S
        for name in running:
            try:
                self.procs[name].wait(timeout=max(0.0, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                # Where it hangs: the node prints its threads' stacks into its log, then dies.
                self.procs[name].send_signal(STACKS_SIGNAL)
                time.sleep(STACKS_WAIT_S)
                self.log(f'{name} did not stop within {STOP_GRACE_S} s: killing it (the '
                         f'stacks of its threads: {self.log_path(name)})')
                self.procs[name].kill()
                self.procs[name].wait()

    def _stop_all(self) -> None:
        self._due.clear()
        others = [n for n in self.procs if n != RECORDER.name]
        self._stop(others)
        if RECORDER.name in self.procs:
            if self.procs[RECORDER.name].poll() is None:
                time.sleep(RECORDER_DRAIN_S)
            self._stop([RECORDER.name])

    def _finish_recording(self) -> None:
        """Reindex a bag whose recorder did not close it (killed, crashed)."""
        proc = self.procs.get(RECORDER.name)
        if self.record is None or proc is None or proc.returncode is None:
            return
        if proc.returncode == 0 and (self.record / 'metadata.yaml').is_file():
            return
        if proc.returncode == EXIT_DISK_FULL:
            self.log(f'recorder: no space left on {self.record.parent}; see '
                     f'{self.log_path(RECORDER.name)} (what was written is a readable bag)')
            return
        from cg_recording.reindex import reindex_bag, ReindexError

        self.log(f'recorder ended uncleanly (exit code {proc.returncode}): reindexing '
                 f'{self.record}')
        try:
            result = reindex_bag(self.record)
        except (ReindexError, OSError) as err:
            self.log(f'reindex of {self.record} failed: {err}')
            return
        self.log(f'reindexed: {result.summary_line()}')

    def _report_tail(self) -> None:
        path = self.log_dir / f'{NODE_NAMES["plant"]}.log'
        if path.is_file():
            for line in path.read_text(encoding='utf-8', errors='replace').splitlines():
                if 'summary:' in line or 'ERROR' in line or 'run complete' in line:
                    self.log(f'plant: {line.strip()}')


def run_graph(scenario: Scenario, *, record: Path | None = None, mode: str = 'lockstep',
              timeout_s: float | None = None, log_dir: Path | None = None,
              sets: Iterable[str] = ()) -> int:
    """
    Run ``scenario`` through the node graph (separate processes); return the exit code.

    0: the run completed. With ``record``, the recorder writes a bag there. ``timeout_s``
    (wall time, default from the scenario's length) stops a run that hangs (exit code 124).
    """
    params = build_params(scenario=scenario, sets=sets, mode=mode)
    return Supervisor(params, record=record, log_dir=log_dir, timeout_s=timeout_s).run()


def with_run_id(params: Mapping[str, Any], run_id: str) -> dict[str, Any]:
    """Return a copy of ``params`` in which every graph node has the parameter ``run_id``."""
    out = {node: {'ros__parameters': dict(section['ros__parameters'])}
           for node, section in params.items()}
    for node in NODE_PARAMETERS:
        out.setdefault(node, {'ros__parameters': {}})['ros__parameters']['run_id'] = run_id
    return out


def _domain_arg(text: str) -> str:
    if text == 'auto' or (text.isdigit() and 0 <= int(text) <= 232):
        return text
    raise argparse.ArgumentTypeError(f"expected 'auto' or a ROS_DOMAIN_ID 0..232; found {text!r}")


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a number; found {text!r}') from None
    if not value > 0 or value == float('inf'):
        raise argparse.ArgumentTypeError(f'must be a finite number > 0; found {text!r}')
    return value


def _parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog='supervisor', description=__doc__.split('\n\n')[0])
    p.add_argument('--params', type=Path, help='ROS parameter file (default: the installed '
                   'cg_bringup/config/cg_mrac.yaml)')
    p.add_argument('--scenario', help='named scenario (cg_sim.scenario.SCENARIOS) laid '
                   'over the parameter file')
    p.add_argument('--set', dest='sets', action='append', default=[], metavar='NODE.KEY=VALUE',
                   help='parameter override, e.g. mrac.gamma_z=2.0 (repeatable)')
    p.add_argument('--no-mrac', action='store_true', help='baseline alone (no MRAC node)')
    p.add_argument('--no-reference', action='store_true',
                   help='no reference node: the controllers take r from any /reference '
                   'publisher (your own node, ros2 topic pub), held between messages')
    p.add_argument('--mode', choices=('lockstep', 'realtime'), help='time mode')
    p.add_argument('--duration-s', type=_positive, help='run length in simulation time (s)')
    p.add_argument('--record', type=Path, metavar='BAG_DIR', help='record a bag there')
    p.add_argument('--log-dir', type=Path, help='node logs and the merged parameter file')
    p.add_argument('--timeout-s', type=_positive, help='wall-time limit of the run (s)')
    p.add_argument('--domain', type=_domain_arg, metavar='auto|N',
                   help='ROS_DOMAIN_ID of the run: N, or auto = one no other cg-mrac run on '
                   "this machine holds (default: the environment's ROS_DOMAIN_ID)")
    p.add_argument('--domain-range', metavar='LO-HI',
                   help='the IDs --domain auto picks from (default: $CG_MRAC_DOMAINS, else '
                   '1-100)')
    return p


def main(argv: list[str] | None = None) -> None:
    """Entry point ``supervisor``."""
    args = _parser().parse_args(argv)
    if args.domain == 'auto':
        try:
            ids = domain_range(args.domain_range)
            os.environ['ROS_DOMAIN_ID'] = str(claim_domain_id(ids=ids))
        except ValueError as err:
            print(f'supervisor: --domain-range: {err}', file=sys.stderr)
            raise SystemExit(EXIT_BAD_PARAMETERS) from None
        except NoFreeDomain as err:
            print(f'supervisor: --domain auto: {err}', file=sys.stderr)
            raise SystemExit(EXIT_NO_FREE_DOMAIN) from None
    elif args.domain_range is not None:
        print('supervisor: --domain-range needs --domain auto', file=sys.stderr)
        raise SystemExit(EXIT_BAD_PARAMETERS)
    elif args.domain is not None:
        os.environ['ROS_DOMAIN_ID'] = args.domain
    try:
        params = build_params(params_file=args.params, scenario=args.scenario, sets=args.sets,
                              mode=args.mode, duration_s=args.duration_s,
                              mrac=False if args.no_mrac else None,
                              reference=False if args.no_reference else None)
        sup = Supervisor(params, record=args.record, log_dir=args.log_dir,
                         timeout_s=args.timeout_s)
    except (ParameterError, FileNotFoundError, ValueError) as err:
        print(f'supervisor: {err}', file=sys.stderr)
        raise SystemExit(EXIT_BAD_PARAMETERS) from None
    if args.record is not None and args.record.exists():
        print(f'supervisor: --record {args.record}: exists already; give a new bag directory',
              file=sys.stderr)
        raise SystemExit(EXIT_BAD_PARAMETERS)
    try:
        code = sup.run()
    except FileNotFoundError as err:
        print(f'supervisor: {err}', file=sys.stderr)
        code = EXIT_BAD_PARAMETERS
    raise SystemExit(code)


if __name__ == '__main__':
    main()

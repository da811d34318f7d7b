"""
Helpers of the node-graph tests: start real node processes, watch the graph from the test.

``NodeProcesses`` starts the nodes of ``cg_bringup.graph`` (one OS process each) with one
parameter file and always kills what is left; ``Probe`` is an rclpy node in the test process
(own context, own spin thread) that records the graph's topics by stamp and calls services;
``simulate_alpha`` is the in-process loop of ``cg_sim.simulator`` with MRAC (and baseline
k_i) retunes at given steps (the reference a live retune is checked against). ``Supervised``
runs the ``supervisor`` executable as a user does (its stderr in a file, the pids of what it
started), and ``bag_columns`` reads a recorded topic back with an independent reader (mcap_ros2).

Over 400 lines: one toolbox of the graph tests: node processes, probe, bags.
"""
from __future__ import annotations

import os
from pathlib import Path
import re
import signal
import subprocess
import threading
import time
from typing import Any, Callable, Mapping

from cg_bringup.graph import find_executable, graph_nodes, node_command, NODES, write_params
from cg_common.interfaces import FIELDS, MATCHED_KEY
from cg_mrac.laws import make_law
from cg_plant.reference import reference_value
from cg_sim.scenario import Scenario
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

__all__ = ['PROBE_NAME', 'Neighbour', 'NodeProcesses', 'Probe', 'Supervised', 'alive',
           'bag_columns', 'plant_summary', 'rss_mib', 'simulate_alpha', 'status_values',
           'wait_until']

PROBE_NAME = 'probe'


def wait_until(predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
    """Poll ``predicate`` every 20 ms; AssertionError naming ``what`` after ``timeout_s``."""
    end = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError(f'timed out after {timeout_s} s waiting for {what}')
        time.sleep(0.02)


class NodeProcesses:
    """The graph's node processes for one parameter mapping (context manager: kills on exit)."""

    def __init__(self, params: Mapping[str, Any], workdir: Path) -> None:
        self.params = params
        self.workdir = Path(workdir)
        self.params_file = write_params(params, self.workdir / 'params.yaml')
        self.procs: dict[str, subprocess.Popen] = {}
        self._restarts: dict[str, int] = {}

    def log_path(self, name: str) -> Path:
        """Where node ``name``'s stderr goes (restarts get their own file)."""
        n = self._restarts.get(name, 0)
        return self.workdir / (f'{name}.log' if n == 0 else f'{name}.{n}.log')

    def start(self, name: str) -> subprocess.Popen:
        """Start (or restart) node ``name``."""
        spec = {s.name: s for s in NODES}[name]
        if name in self.procs:
            self._restarts[name] = self._restarts.get(name, 0) + 1
        out = open(self.log_path(name), 'w', encoding='utf-8')
        proc = subprocess.Popen(node_command(spec, self.params_file), stdout=out,
                                stderr=subprocess.STDOUT, start_new_session=True)
        out.close()
        self.procs[name] = proc
        return proc

    def start_all(self, skip: tuple[str, ...] = ()) -> None:
        """Start every node of the graph (minus ``skip``)."""
        for spec in graph_nodes(self.params):
            if spec.name not in skip:
                self.start(spec.name)

    def log(self, name: str) -> str:
        """Text of node ``name``'s current log."""
        return self.log_path(name).read_text(encoding='utf-8', errors='replace')

    def signal(self, name: str, signum: int) -> None:
        """Send ``signum`` to node ``name``."""
        self.procs[name].send_signal(signum)

    def kill_all(self) -> None:
        """SIGKILL whatever still runs."""
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.kill()
            proc.wait()

    def __enter__(self) -> 'NodeProcesses':
        return self

    def __exit__(self, *exc: object) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        end = time.monotonic() + 3.0
        for proc in self.procs.values():
            try:
                proc.wait(timeout=max(0.0, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        self.kill_all()


def plant_summary(text: str) -> dict[str, str]:
    """Key -> value of the plant's last ``summary:`` log line (empty if none)."""
    lines = [ln for ln in text.splitlines() if 'summary:' in ln]
    if not lines:
        return {}
    items = (item.strip().partition('=') for item in lines[-1].split('summary:', 1)[1].split(','))
    return {k: v for k, sep, v in items if sep}


def rss_mib(pid: int) -> float:
    """Resident set size of process ``pid`` (MiB; 0 when it is gone)."""
    try:
        with open(f'/proc/{pid}/status', encoding='ascii') as handle:
            line = next(ln for ln in handle if ln.startswith('VmRSS:'))
    except (OSError, StopIteration):
        return 0.0
    return int(line.split()[1]) / 1024.0


def status_values(status) -> dict[str, str]:
    """Key -> value of a DiagnosticStatus."""
    return {v.key: v.value for v in status.values}


class Neighbour:
    """
    ``python -m cg_testing.hostile ARGS``: a careless or hostile neighbour, started and waiting.

    ``fire()`` sends SIGUSR1 (it creates its publisher and acts); ``close()`` ends it and returns
    its report (the JSON line it printed when done, {} if none).
    """

    def __init__(self, *args: str, env: Mapping[str, str] | None = None) -> None:
        import sys
        self.proc = subprocess.Popen([sys.executable, '-m', 'cg_testing.hostile', *args],
                                     stdout=subprocess.PIPE, text=True,
                                     env=dict(env) if env is not None else None)
        line = self.proc.stdout.readline()
        assert '"ready"' in line, line

    def fire(self) -> None:
        """Act now."""
        self.proc.send_signal(signal.SIGUSR1)

    def close(self) -> dict:
        """End the neighbour; return its report."""
        import json
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            out, _ = self.proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, _ = self.proc.communicate()
        lines = [ln for ln in out.splitlines() if ln.startswith('{')]
        return json.loads(lines[-1]) if lines else {}


def alive(pid: int) -> bool:
    """Return True while process ``pid`` exists and is not a zombie."""
    try:
        with open(f'/proc/{pid}/stat', encoding='ascii') as handle:
            return handle.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except (FileNotFoundError, ProcessLookupError):
        return False


class Supervised:
    """
    The ``supervisor`` executable run as a user runs it, its stderr in ``<log_dir>/sup.err``.

    ``pids()`` maps node -> pid of every process it said it started (respawns too: the newest).
    """

    def __init__(self, log_dir: Path, *args: str, env: Mapping[str, str] | None = None) -> None:
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.err_path = self.log_dir / 'sup.err'
        self._err = open(self.err_path, 'w', encoding='utf-8')
        exe = find_executable('cg_bringup', 'supervisor')
        self.proc = subprocess.Popen([str(exe), '--log-dir', str(self.log_dir), *args],
                                     stdout=self._err, stderr=subprocess.STDOUT,
                                     env=dict(env) if env is not None else None,
                                     start_new_session=True)

    def text(self) -> str:
        """Return what the supervisor printed so far."""
        return self.err_path.read_text(encoding='utf-8', errors='replace')

    def pids(self) -> dict[str, int]:
        """Node -> pid of the newest process the supervisor started for it."""
        return {m.group(1): int(m.group(2))
                for m in re.finditer(r'started (\w+) \(pid (\d+)\)', self.text())}

    def all_pids(self) -> list[int]:
        """Every pid the supervisor started (respawns included)."""
        return [int(p) for p in re.findall(r'started \w+ \(pid (\d+)\)', self.text())]

    def node_log(self, name: str) -> str:
        """Text of node ``name``'s log."""
        return (self.log_dir / f'{name}.log').read_text(encoding='utf-8', errors='replace')

    def wait(self, timeout_s: float) -> int:
        """Wait for the supervisor to end; return its exit code."""
        return self.proc.wait(timeout=timeout_s)

    def close(self) -> None:
        """Kill the supervisor's process group if still there (the test failed)."""
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
        for pid in self.all_pids():
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
        self._err.close()

    def __enter__(self) -> 'Supervised':
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def bag_columns(bag: Path, topic: str) -> tuple[np.ndarray, dict[str, np.ndarray], list[str]]:
    """
    Read ``topic`` of a recorded bag with mcap_ros2: (stamps ns, field -> values, frame_ids).

    Sorted by stamp; every message is kept (duplicates show as repeated stamps).
    """
    from mcap_ros2.reader import read_ros2_messages

    mcap = next(Path(bag).glob('*.mcap'))
    rows = []
    for m in read_ros2_messages(str(mcap), topics=[topic]):
        msg = m.ros_msg
        rows.append((msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
                     tuple(msg.position), msg.header.frame_id))
    rows.sort(key=lambda row: row[0])
    stamps = np.array([r[0] for r in rows], dtype=np.int64)
    values = np.array([r[1] for r in rows], dtype=float).reshape(len(rows), len(FIELDS[topic]))
    cols = {name: values[:, i] for i, name in enumerate(FIELDS[topic])}
    return stamps, cols, [r[2] for r in rows]


def _qos(depth: int = 100000) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


class Probe:
    """
    An rclpy node in the test process recording topics by stamp (spins in a thread).

    ``samples[topic]`` is a list of (t_ns, values tuple) in arrival order; ``statuses`` a list of
    (wall time, DiagnosticStatus). Name it in the plant's ``wait_for`` so that step 0 waits for it.
    """

    def __init__(self, topics: tuple[str, ...] = tuple(FIELDS), *, name: str = PROBE_NAME,
                 setup: Callable[[Any], None] | None = None) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        if setup is not None:
            setup(self.node)  # extra publishers/subscriptions, before spinning starts
        self.samples: dict[str, list[tuple[int, tuple[float, ...]]]] = {t: [] for t in topics}
        self.statuses: list[tuple[float, Any]] = []
        self._lock = threading.Lock()
        # Raw (serialized) samples: cheap to take while the graph runs, decoded on demand.
        self._raw: dict[str, list[bytes]] = {t: [] for t in topics}
        self._subs = {topic: self.node.create_subscription(
            JointState, topic, self._raw[topic].append, _qos(), raw=True)
            for topic in topics}
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 1000)
        # The start handshake (cg_common.interfaces.MATCHED_KEY): the plant waits until this
        # probe's subscriptions have matched their publishers, so no first sample is missed.
        self._status = self.node.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.node.create_timer(0.2, self._report_matched)
        self._executor = EventsExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop and self.context.ok():
            self._executor.spin_once(timeout_sec=0.05)

    def _decode(self, topic: str) -> list[tuple[int, tuple[float, ...]]]:
        raw = self._raw[topic]
        new, done = raw[len(self.samples[topic]):], self.samples[topic]
        for data in new:
            msg = deserialize_message(data, JointState)
            done.append((msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
                         tuple(msg.position)))
        return done

    def _report_matched(self) -> None:
        status = DiagnosticStatus(name=self.node.get_name(), message='probe', values=[
            KeyValue(key=MATCHED_KEY + t, value=str(sub.get_publisher_count()))
            for t, sub in self._subs.items()])
        self._status.publish(DiagnosticArray(status=[status]))

    def _on_diag(self, msg: DiagnosticArray) -> None:
        with self._lock:
            self.statuses.extend((time.monotonic(), s) for s in msg.status)

    def wait_matched(self, topics: tuple[str, ...], timeout_s: float = 120.0) -> None:
        """
        Wait until each of ``topics`` has a matched publisher.

        Start the plant after this, so that no early sample of a running node is missed.
        """
        for topic in topics:
            wait_until(lambda t=topic: self._subs[t].get_publisher_count() > 0, timeout_s,
                       f'a publisher of {topic} matched to the probe')

    def last_stamp(self, topic: str) -> int:
        """Stamp (ns) of the newest sample on ``topic`` (-1 if none)."""
        raw = self._raw[topic]
        if not raw:
            return -1
        msg = deserialize_message(raw[-1], JointState)
        return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec

    def column(self, topic: str, field: str) -> tuple[np.ndarray, np.ndarray]:
        """
        (stamps ns, values) of ``field`` on ``topic``, one per stamp, sorted by stamp.

        A node answers a re-sent y_k by re-sending its answer (docs/faults.md): the same sample
        twice, which is dropped here after checking that it is the same; two different samples
        with one stamp fail.
        """
        idx = FIELDS[topic].index(field)
        by_stamp: dict[int, tuple[float, ...]] = {}
        for t_ns, values in self._decode(topic):
            seen = by_stamp.setdefault(t_ns, tuple(values))
            assert seen == tuple(values), f'{topic}: two different samples stamped {t_ns}'
        data = sorted(by_stamp.items())
        return (np.array([t for t, _ in data], dtype=np.int64),
                np.array([v[idx] for _, v in data], dtype=float))

    def find_status(self, name: str, text: str, after: float = 0.0, last: bool = False):
        """Return the first (``last``: the newest) status ``name`` whose message has ``text``."""
        with self._lock:
            found = [s for wall, s in self.statuses
                     if wall >= after and s.name == name and text in s.message]
        return (found[-1] if last else found[0]) if found else None

    def set_parameters(self, node: str, params: list[Parameter], timeout_s: float = 60.0):
        """Call ``/<node>/set_parameters`` (the real service); return the SetParametersResults."""
        request = SetParameters.Request(parameters=[p.to_parameter_msg() for p in params])
        return self.call(SetParameters, f'/{node}/set_parameters', request, timeout_s).results

    def call(self, srv_type: type, name: str, request: Any, timeout_s: float = 60.0) -> Any:
        """
        Call service ``name`` and return its response.

        A fresh client can see the service before the server has matched the client's response
        reader (the response is then dropped), so the request is re-sent every few seconds; the
        requests used here (set a parameter, reset, enable) are idempotent.
        """
        client = self.node.create_client(srv_type, name)
        end = time.monotonic() + timeout_s
        try:
            if not client.wait_for_service(timeout_sec=timeout_s):
                raise AssertionError(f'{name} not available')
            while time.monotonic() < end:
                future = client.call_async(request)
                resend = time.monotonic() + 3.0
                while not future.done() and time.monotonic() < min(resend, end):
                    time.sleep(0.02)
                if future.done():
                    return future.result()
                client.remove_pending_request(future)
            raise AssertionError(f'no response from {name} within {timeout_s} s')
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        """Stop spinning and shut the probe's context down."""
        self._stop = True
        self._thread.join(timeout=5.0)
        self._executor.remove_node(self.node)
        self._executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        del self._executor, self._subs
        self.context.destroy()  # the DDS participant goes now, not at garbage collection


def simulate_alpha(scenario: Scenario,
                   mrac_changes: Mapping[int, Mapping[str, Any]] | None = None,
                   k_i_changes: Mapping[int, float] | None = None) -> np.ndarray:
    """
    Return the true alpha_k of ``scenario`` as ``cg_sim.simulator.simulate`` does.

    ``law.update_settings(**mrac_changes[k])`` is applied just before step k (a live retune),
    and ``set_k_i(k_i_changes[k])`` on the baseline (what the baseline node does on a live k_i).
    """
    plant = scenario.plant.make_plant()
    baseline = scenario.baseline.make_controller()
    law = make_law(scenario.law, scenario.mrac) if scenario.mrac_enabled else None
    dt_s, dt_ns = scenario.plant.dt_s, scenario.plant.dt_ns
    alpha = np.zeros(scenario.n_steps)
    for k in range(scenario.n_steps):
        if law is not None and mrac_changes and k in mrac_changes:
            law.update_settings(**mrac_changes[k])
        if k_i_changes and k in k_i_changes:
            baseline.set_k_i(k_i_changes[k])
        alpha[k] = plant.x[0]
        y = plant.measure()
        r = reference_value(scenario.reference, k * dt_ns)
        u = baseline.step(y, r, dt_s).u_bl
        if law is not None:
            u += law.step(y, r, dt_s).u_ad
        plant.step(u)
    return alpha

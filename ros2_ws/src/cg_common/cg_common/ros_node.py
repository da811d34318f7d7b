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
What every node of the graph shares: QoS profiles, the Jazzy main() shape, a start-up guard.

``run(make_node)`` creates the node, spins it until it finishes (``node.exit_code`` set) or
SIGINT/SIGTERM arrives, and shuts down without a traceback: the signals set a flag
(``cg_common.entry``) checked between callbacks, so no callback is cut off half-way and the
context stays valid until the node has logged its summary and been destroyed. Any number of
signals at any time end the node with exit code 0. A node whose parameters are bad exits with
code 2 and a one-line error naming the parameter. A node shapes the loop through ``RunHooks``
(its own turn of the loop, a drain after it ended, a last word before it is destroyed, an exit
code). Every node has the real-time parameters of ``cg_common.rt_settings`` (``rt_priority``,
``cpu_affinity``, ``lock_memory``; off by default), declared and applied here once the node is
created; a refusal by the OS is a WARN and the node runs normally.
"""
from __future__ import annotations

import os
import sys
from typing import Callable

from cg_common.entry import catch_stop_signals, stop_signal
from cg_common.errors import ParameterError, StartError
from cg_common.exit_codes import EXIT_BAD_PARAMETERS
from cg_common.interfaces import ADMITTED_TOPICS, GRAPH_LEASE_S, QOS
from cg_common.ros_params import SettingsParameters
from cg_common.ros_qos import qos_profile
from cg_common.rt_settings import apply_rt_settings, RtGrant, RtSettings
import rclpy
from rclpy.event_handler import QoSRequestedIncompatibleQoSInfo, SubscriptionEventCallbacks
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.signals import SignalHandlerOptions

__all__ = ['RunHooks', 'UnmatchedPublishers', 'admitted', 'apply_node_rt', 'graph_dds_defaults',
           'make_executor', 'publisher_qos', 'run', 'set_default_executor', 'subscriber_qos']

SPIN_TIMEOUT_S = 0.1
#: The graph's Fast DDS profiles (config/fastdds_graph.xml, docker/fastdds_udp.xml) name their
#: reader profile so: a profile that holds it wants its history memory policies applied.
GRAPH_PROFILE_MARK = 'cg_mrac_graph_reader'
_PROFILE_VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
#: glibc mallopt parameter M_MMAP_THRESHOLD, and the threshold set (bytes).
_M_MMAP_THRESHOLD, _MMAP_THRESHOLD = -3, 1 << 20


def _lease(topic: str) -> float | None:
    return GRAPH_LEASE_S if topic in ADMITTED_TOPICS else None


def publisher_qos(topic: str) -> QoSProfile:
    """
    Return the QoS every publisher of ``topic`` uses (``interfaces.QOS``).

    A per-step topic's publishers also offer the graph's liveliness lease
    (``interfaces.GRAPH_LEASE_S``): the graph's subscriptions match only such publishers.
    """
    return qos_profile(*QOS[topic], lease_s=_lease(topic))


def subscriber_qos(topic: str, *, newest_only: bool = False,
                   any_publisher: bool = False) -> QoSProfile:
    """
    Return the QoS of a subscriber of ``topic``: reliable, volatile (``interfaces.QOS``).

    ``newest_only=True``: keep-last 1, a sample not yet taken when the next arrives is replaced
    by it. A controller answers y_k before the plant can send y_{k+1}, so in lock-step nothing
    is ever replaced; in real time a controller that fell behind skips to the newest state
    instead of working through stale ones (bounded latency).

    A per-step topic's subscription requests the graph's liveliness lease, so DDS matches it
    only with publishers of the graph (``interfaces.GRAPH_LEASE_S``); ``any_publisher=True``
    (the controllers' /reference with ``external_reference``) requests none and matches every
    publisher, ``ros2 topic pub`` included.
    """
    reliability, durability, depth = QOS[topic]
    return qos_profile(reliability, durability, 1 if newest_only else depth,
                       lease_s=None if any_publisher else _lease(topic))


def admitted(qos: QoSProfile) -> bool:
    """
    Return True for an offered QoS that the graph's subscriptions match (a graph publisher).

    ``qos`` as discovery reports it (``Node.get_publishers_info_by_topic``): its liveliness
    lease is at most ``interfaces.GRAPH_LEASE_S``.
    """
    lease = qos.liveliness_lease_duration.nanoseconds
    return 0 < lease <= GRAPH_LEASE_S * 1_000_000_000


class UnmatchedPublishers:
    """
    The publishers DDS did not match with a node's subscriptions (not of this graph), per topic.

    ``callbacks(topic)`` are the subscription's event callbacks: each publisher whose offered
    QoS the subscription cannot take (no graph lease, ``subscriber_qos``) is counted and named in
    one WARN line; ``counts`` holds the number per topic (reported on /diagnostics as
    ``unmatched_publishers``).
    """

    def __init__(self, node: Node) -> None:
        self._node = node
        self.counts: dict[str, int] = {}

    def callbacks(self, topic: str) -> SubscriptionEventCallbacks:
        """Return the event callbacks of a subscription of ``topic``."""
        return SubscriptionEventCallbacks(
            incompatible_qos=lambda info, t=topic: self._on_incompatible(t, info))

    def _on_incompatible(self, topic: str, info: QoSRequestedIncompatibleQoSInfo) -> None:
        self.counts[topic] = info.total_count
        self._node.get_logger().warn(
            f'{topic}: a publisher that is not of this graph appeared (its QoS offers no '
            f'liveliness lease of at most {GRAPH_LEASE_S} s, as every graph node does; '
            f'incompatible policy id {info.last_policy_kind}): DDS does not match it, none of '
            f'its samples reach this node ({info.total_count} on {topic} so far)')

    @property
    def total(self) -> int:
        """Return the number of unmatched publishers seen on all topics."""
        return sum(self.counts.values())


class RunHooks:
    """
    What ``run`` calls on the node it runs; a node class overrides what it needs.

    The defaults are a plain node's: no exit code of its own, ``spin_once`` as a turn of the
    loop, nothing to drain, nothing to say at the end. (Named so as not to collide with rclpy's
    ``LifecycleNode.on_shutdown(state)`` transition callback.)
    """

    #: Set by the node to end the loop with this exit code; None: the loop goes on.
    exit_code: int | None = None

    def serve(self) -> None:
        """
        Do one turn of ``run``'s loop, within about SPIN_TIMEOUT_S.

        Default: ``self.executor.spin_once(SPIN_TIMEOUT_S)`` (``self.executor``: the executor
        ``run`` added the node to). The recorder takes its messages in batches here.
        """
        self.executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)

    def drain(self) -> None:
        """
        Finish what is in flight once the loop ended, however; the context is still valid.

        ``stop_signal()`` says whether a signal ended the loop. Default: nothing.
        """

    def before_shutdown(self) -> None:
        """
        Say the last word (summary, closing a file): ``run``'s last call, also after an error.

        The executor and the context are still there; it may still set ``exit_code``. Default:
        nothing.
        """


def make_executor() -> Executor:
    """
    Return the executor of the graph's nodes: the default of ``run``'s ``executor_factory``.

    rclpy's EventsExecutor (C++ event queue, much less overhead per message), unless
    ``set_default_executor`` chose another factory.
    """
    if _default_executor is not None:
        return _default_executor()
    from rclpy.experimental import EventsExecutor
    return EventsExecutor()


_default_executor: Callable[[], Executor] | None = None


def set_default_executor(factory: Callable[[], Executor] | None) -> None:
    """
    Make ``make_executor`` return ``factory()`` from now on (None: the EventsExecutor again).

    A hook for the benchmarks (``bench/bench_lockstep.py --executor single``), which compare
    executors in the graph's own processes; the nodes themselves never call it.
    """
    global _default_executor
    _default_executor = factory


def graph_dds_defaults(environ=None) -> list[str]:
    """
    Before ``rclpy.init``: set what the graph's processes need of the C libraries; say what.

    - ``RMW_FASTRTPS_USE_QOS_FROM_XML=1`` when the Fast DDS profile in use is the graph's own
      (``GRAPH_PROFILE_MARK``) and the variable is unset: rmw_fastrtps reads the readers' history
      memory policy (DYNAMIC: a 20 MB sample's buffer is freed once taken) from XML only then.
    - glibc's mmap threshold fixed at 1 MiB (``mallopt``): a large freed buffer (a 20 MB message)
      goes back to the OS; with glibc's default the threshold rises to the largest buffer freed
      and the next one is kept in the heap for the rest of the run.

    Returns the names of what was set (for the log).
    """
    environ = os.environ if environ is None else environ
    done = []
    if 'RMW_FASTRTPS_USE_QOS_FROM_XML' not in environ:
        path = next((environ[v] for v in _PROFILE_VARS if environ.get(v)), '')
        try:
            with open(path, encoding='utf-8', errors='replace') as handle:
                marked = GRAPH_PROFILE_MARK in handle.read()
        except OSError:
            marked = False
        if marked:
            environ['RMW_FASTRTPS_USE_QOS_FROM_XML'] = '1'
            done.append('RMW_FASTRTPS_USE_QOS_FROM_XML=1')
    try:
        import ctypes
        if ctypes.CDLL(None).mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD) == 1:
            done.append(f'mmap threshold {_MMAP_THRESHOLD} bytes')
    except (OSError, AttributeError):  # not glibc: its own allocator's policy stands
        pass
    return done


def apply_node_rt(node: Node) -> RtGrant:
    """
    Declare ``RtSettings`` on ``node``, ask the OS for them, log and return what was granted.

    Every refusal is one WARN line saying what would grant it; the node runs on normally. The
    grant is also kept as ``node.rt_granted`` (the plant reports it).
    """
    settings = SettingsParameters(node, RtSettings()).settings
    grant = apply_rt_settings(settings)
    for warning in grant.warnings:
        node.get_logger().warn(warning)
    if settings.any_asked:
        node.get_logger().info('real-time settings: ' + ', '.join(
            f'{key}={value}' for key, value in grant.values()))
    node.rt_granted = grant
    return grant


def run(make_node: Callable[[], Node], args: list[str] | None = None, *,
        executor_factory: Callable[[], Executor] = make_executor) -> int:
    """
    Create the node with ``make_node``, spin it, shut down cleanly; return the exit code.

    SIGINT and SIGTERM only set a flag (``cg_common.entry``; the console scripts set it up before
    the node's imports, ``run`` does if nobody did). It is checked before the node is created and
    between spins (every SPIN_TIMEOUT_S at the latest); then the node logs its summary
    (``before_shutdown``) while the context is still valid, the executor and the node are
    destroyed and rclpy is shut down. The handler is never put back: a signal during the
    teardown, where C++ calls back into Python, has nothing to raise.

    The node's ``RunHooks`` shape the loop (a node that is not a ``RunHooks`` gets the
    defaults): ``serve()`` until ``exit_code`` is set or a signal came, then ``drain()``, and
    ``before_shutdown()`` last, also after an error.

    Once created, the node gets its real-time parameters (``apply_node_rt``); before rclpy is
    initialised, ``graph_dds_defaults`` sets what the C libraries need.

    ``executor_factory`` makes the executor (``make_executor``: the graph's). Exit code:
    ``node.exit_code`` after ``before_shutdown`` (None: 0, so 0 when a signal ended the node),
    EXIT_BAD_PARAMETERS for bad parameters (one line), ``err.exit_code`` for a ``StartError``.
    """
    catch_stop_signals()
    if stop_signal() is not None:
        return 0
    graph_dds_defaults()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    executor = None
    code = None
    try:
        if stop_signal() is None:
            node = make_node()
            hooks = node if isinstance(node, RunHooks) else _Defaults(node)
        if node is not None and stop_signal() is None:
            apply_node_rt(node)
            executor = executor_factory()
            executor.add_node(node)
            while stop_signal() is None and hooks.exit_code is None:
                hooks.serve()
            hooks.drain()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ParameterError, InvalidParameterTypeException, InvalidParameterValueException,
            ParameterException) as err:
        print(f'[ERROR] bad parameter: {err}', file=sys.stderr, flush=True)
        code = EXIT_BAD_PARAMETERS
    except StartError as err:
        print(f'[ERROR] {err}', file=sys.stderr, flush=True)
        code = err.exit_code
    finally:
        if node is not None:
            hooks.before_shutdown()
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    if code is None:
        code = (hooks.exit_code if node is not None else None) or 0
    return code


class _Defaults(RunHooks):
    """``RunHooks``' defaults for a node that is not a ``RunHooks``."""

    def __init__(self, node: Node) -> None:
        self._node = node

    @property
    def executor(self) -> Executor | None:
        """Return the node's executor."""
        return self._node.executor

"""
Reference: plain rclpy lock-step ping-pong, plant -> two controllers -> plant, 3 processes.

The plant publishes sensor_msgs/JointState on /pp/state (reliable, keep-last 10); each of two
controller processes answers on /pp/u1 or /pp/u2 with the same stamp; when both answers for step
k are in, the plant publishes step k+1. Round trips/s and the per-step latency (state publish ->
both answers received) are what a lock-step graph of this shape can reach at best.

It also checks whether a process spinning rclpy's executor exits on SIGINT and on SIGTERM
(``--shutdown-check``), which matters for ``rclpy.experimental.EventsExecutor``.

Run alone::

    ./run.sh exec python bench/ref_pingpong.py --steps 5000 --executor single
    ./run.sh exec python bench/ref_pingpong.py --steps 5000 --executor events
    ./run.sh exec python bench/ref_pingpong.py --steps 5000 --executor events_once --messages raw
    ./run.sh exec python bench/ref_pingpong.py --shutdown-check
"""
from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import time

from benchlib import percentile, ros_env, Row, spawn, stop, wait_json
from graphrun import process_cpu_s

__all__ = ['measure', 'rows', 'shutdown_check']

#: single: SingleThreadedExecutor.spin(); events: EventsExecutor.spin(); events_once: a loop of
#: EventsExecutor.spin_once(timeout_sec=0.1) (spin() delivers nothing here: docs/benchmarks.md).
EXECUTORS = ('single', 'events', 'events_once')


def _make_executor(kind: str):
    import rclpy.executors
    if kind == 'single':
        return rclpy.executors.SingleThreadedExecutor()
    if kind in ('events', 'events_once'):
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    raise ValueError(f'unknown executor {kind!r}; expected one of {EXECUTORS}')


#: QoS choices: 'depth10' (reliable, volatile, keep-last 10: the reference of the notes) and
#: 'graph' (what cg_common.interfaces.QOS gives the per-step topics: reliable, transient local,
#: keep-last 1000).
QOS_CHOICES = ('depth10', 'graph')


def _qos():
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    if os.environ.get('CG_PP_QOS', 'depth10') == 'graph':
        return QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


MESSAGE_CHOICES = ('objects', 'raw')


def _raw() -> bool:
    """Exchange serialised bytes (cg_common.cdr_vector, as the graph's nodes do) or objects."""
    return os.environ.get('CG_PP_MSG', 'objects') == 'raw'


def _run(executor, kind: str) -> None:
    """Spin ``executor`` until shutdown: spin(), or a spin_once loop for ``events_once``."""
    import rclpy
    if kind == 'events_once':
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    else:
        executor.spin()


def _spin(node, kind: str) -> None:
    """Spin ``node`` on the chosen executor with the Jazzy shutdown shape."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    executor = _make_executor(kind)
    executor.add_node(node)
    try:
        _run(executor, kind)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        try:
            executor.shutdown()
        except Exception:  # noqa: BLE001 - best effort at exit
            pass
        node.destroy_node()
        rclpy.try_shutdown()


def _controller(name: str, out_topic: str, kind: str) -> None:
    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from cg_common.cdr_vector import VectorCodec
    rclpy.init()
    node = Node(name)
    pub = node.create_publisher(JointState, out_topic, _qos())
    state_codec, u_codec = VectorCodec(['alpha', 'q']), VectorCodec(['u'])

    def on_state(msg: JointState) -> None:
        out = JointState()
        out.header.stamp = msg.header.stamp
        out.name = ['u']
        out.position = [-0.5 * msg.position[0] - 0.1 * msg.position[1]]
        pub.publish(out)

    def on_state_raw(data: bytes) -> None:
        t_ns, (alpha, q) = state_codec.decode(data)
        pub.publish(u_codec.encode(t_ns, (-0.5 * alpha - 0.1 * q,)))

    raw = _raw()
    node.create_subscription(JointState, '/pp/state', on_state_raw if raw else on_state,
                             _qos(), raw=raw)
    print(json.dumps({'ready': name}), flush=True)
    _spin(node, kind)


def _plant(steps: int, warmup: int, kind: str) -> None:
    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = Node('pp_plant')
    pub = node.create_publisher(JointState, '/pp/state', _qos())
    got: dict[str, int] = {'u1': -1, 'u2': -1}
    st = {'k': 0, 't_pub': 0.0, 't0': 0.0, 'lat': [], 'done': False}
    x = [0.01, 0.0]

    from cg_common.cdr_vector import VectorCodec
    raw = _raw()
    state_codec, u_codec = VectorCodec(['alpha', 'q']), VectorCodec(['u'])

    def publish(k: int) -> None:
        if raw:
            msg = state_codec.encode(k, x)
        else:
            msg = JointState()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k, 1_000_000_000)
            msg.name = ['alpha', 'q']
            msg.position = x
        st['t_pub'] = time.perf_counter()
        pub.publish(msg)

    def on_u(which: str, msg) -> None:
        if raw:
            k = u_codec.decode(msg)[0]
        else:
            k = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        got[which] = k
        if got['u1'] != st['k'] or got['u2'] != st['k'] or st['done']:
            return
        now = time.perf_counter()
        if st['k'] >= warmup:
            st['lat'].append(now - st['t_pub'])
        if st['k'] == warmup:
            st['t0'] = st['t_pub']
            st['cpu0'] = time.process_time()
        st['k'] += 1
        if st['k'] >= warmup + steps:
            st['done'] = True
            wall = now - st['t0']
            lat = st['lat']
            print(json.dumps({'steps': steps, 'wall_s': wall, 'rate': steps / wall,
                              'plant_cpu_s': time.process_time() - st['cpu0'],
                              'p50_us': percentile(lat, 50) * 1e6,
                              'p99_us': percentile(lat, 99) * 1e6,
                              'max_us': max(lat) * 1e6}), flush=True)
            raise SystemExit(0)
        publish(st['k'])

    node.create_subscription(JointState, '/pp/u1', lambda m: on_u('u1', m), _qos(), raw=raw)
    node.create_subscription(JointState, '/pp/u2', lambda m: on_u('u2', m), _qos(), raw=raw)

    def start() -> None:
        # wait until both controllers are matched both ways, then kick step 0
        if pub.get_subscription_count() < 2 or node.count_publishers('/pp/u1') < 1 or \
                node.count_publishers('/pp/u2') < 1:
            return
        timer.cancel()
        publish(0)

    timer = node.create_timer(0.2, start)
    executor = _make_executor(kind)
    executor.add_node(node)
    try:
        _run(executor, kind)
    except SystemExit:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def measure(steps: int = 5000, executor: str = 'single', warmup: int = 300,
            timeout_s: float = 120.0, qos: str = 'depth10', messages: str = 'objects',
            profile: str = 'default') -> dict:
    """
    Run the 3-process ping-pong and return rate (round trips/s) and latency (us).

    ``profile`` 'graph': the processes get the graph's Fast DDS profile, as the supervisor gives
    its nodes (config/fastdds_graph.xml: 4 s lease, 50 ms writer heartbeat); 'default': Fast
    DDS's defaults.

    The controllers are stopped with SIGINT afterwards; ``ctrl_exit_s`` is how long they took
    (inf when they had to be killed).
    """
    env = ros_env()
    if profile == 'graph':
        from cg_bringup.supervisor import node_environment
        env = node_environment(env)
    env['CG_PP_QOS'] = qos
    env['CG_PP_MSG'] = messages
    me = os.path.abspath(__file__)
    ctrls = [spawn([sys.executable, me, '--role', 'ctrl', '--name', f'pp_c{i}',
                    '--out', f'/pp/u{i}', '--executor', executor], env) for i in (1, 2)]
    plant = None
    try:
        for c in ctrls:
            wait_json(c, 30.0)
        time.sleep(0.5)
        cpu0 = [process_cpu_s(c.pid) for c in ctrls]
        plant = spawn([sys.executable, me, '--role', 'plant', '--steps', str(steps),
                       '--warmup', str(warmup), '--executor', executor], env)
        result = wait_json(plant, timeout_s)
        ctrl_cpu = sum(process_cpu_s(c.pid) - c0 for c, c0 in zip(ctrls, cpu0))
        # controllers' CPU includes the warm-up steps: scale to the timed steps
        ctrl_cpu *= steps / (steps + warmup)
        result['cpu_ms_per_step'] = 1e3 * (ctrl_cpu + result['plant_cpu_s']) / steps
        plant.wait(timeout=10)
    finally:
        took = stop(ctrls, signal.SIGINT, 5.0)
        if plant is not None:
            stop([plant], signal.SIGINT, 5.0)
    result['ctrl_exit_s'] = max(took.values())
    result['executor'] = executor
    result['qos'] = qos
    result['messages'] = messages
    result['profile'] = profile
    return result


def shutdown_check(executor: str, sig: int, busy: bool = False,
                   timeout_s: float = 5.0) -> float:
    """
    Seconds a spinning controller process takes to exit on ``sig`` (inf: needed SIGKILL).

    ``busy`` False: the process spins idle; True: it is stopped right after a ping-pong run.
    """
    env = ros_env()
    me = os.path.abspath(__file__)
    proc = spawn([sys.executable, me, '--role', 'ctrl', '--name', 'pp_sd', '--out', '/pp/sd',
                  '--executor', executor], env)
    try:
        wait_json(proc, 30.0)
        time.sleep(1.0)  # let it enter spin()
    except Exception:
        stop([proc], signal.SIGKILL)
        raise
    return next(iter(stop([proc], sig, timeout_s).values()))


def rows(quick: bool = False) -> list[Row]:
    """Bench rows: ping-pong per executor (SingleThreaded is the reference) + shutdown checks."""
    steps = 2000 if quick else 10000
    single = measure(steps, 'single')
    out = [Row('ping-pong 3 proc, SingleThreadedExecutor (round trips/s)', single['rate'],
               note=f"p50 {single['p50_us']:.0f} us, p99 {single['p99_us']:.0f} us, "
               f"CPU {single['cpu_ms_per_step']:.2f} ms/round trip")]
    events = {'rate': math.nan}
    for kind, label, timeout_s in (('events_once', 'EventsExecutor spin_once loop', 120.0),
                                   ('events', 'EventsExecutor spin()', 20.0)):
        try:
            res = measure(steps, kind, timeout_s=timeout_s)
            out.append(Row(f'ping-pong 3 proc, {label} (round trips/s)', res['rate'],
                           'SingleThreadedExecutor', single['rate'],
                           note=f"p50 {res['p50_us']:.0f} us, p99 {res['p99_us']:.0f} us, "
                           f"CPU {res['cpu_ms_per_step']:.2f} ms/round trip"))
        except RuntimeError:
            out.append(Row(f'ping-pong 3 proc, {label} (round trips/s)', 0.0,
                           'SingleThreadedExecutor', single['rate'],
                           note=f'no round trip completed in {timeout_s:.0f} s'))
            continue
        if kind == 'events_once':
            events = res
    # The graph's message path: serialised bytes both ways, vs objects on the same executor.
    raw = measure(steps, 'events_once', messages='raw')
    out.append(Row('ping-pong 3 proc, EventsExecutor spin_once, serialised bytes (round trips/s)',
                   raw['rate'], 'same with JointState objects', events['rate'],
                   note=f"p50 {raw['p50_us']:.0f} us, p99 {raw['p99_us']:.0f} us, "
                   f"CPU {raw['cpu_ms_per_step']:.2f} ms/round trip"))
    # The graph's own transport settings: the like-for-like reference of the lock-step graph.
    graph = measure(steps, 'events_once', messages='raw', profile='graph')
    out.append(Row("ping-pong 3 proc, serialised bytes, the graph's Fast DDS profile "
                   '(round trips/s)', graph['rate'], "the same, Fast DDS's defaults", raw['rate'],
                   note=f"p50 {graph['p50_us']:.0f} us, p99 {graph['p99_us']:.0f} us, "
                   f"CPU {graph['cpu_ms_per_step']:.2f} ms/round trip"))
    for kind in EXECUTORS:
        for sig in (signal.SIGINT, signal.SIGTERM):
            took = shutdown_check(kind, sig)
            out.append(Row(f'{kind} executor: exit on {signal.Signals(sig).name} (s)', took,
                           target='exits <= 5 s', passed=math.isfinite(took),
                           note='needed SIGKILL' if not math.isfinite(took) else ''))
    return out


def main(argv: list[str] | None = None) -> None:
    """Command line: orchestrate a run, or play one role (used by the orchestrator)."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--role', choices=('plant', 'ctrl'))
    p.add_argument('--name', default='pp_c')
    p.add_argument('--out', default='/pp/u1')
    p.add_argument('--steps', type=int, default=5000)
    p.add_argument('--warmup', type=int, default=300)
    p.add_argument('--executor', choices=EXECUTORS, default='single')
    p.add_argument('--qos', choices=QOS_CHOICES, default='depth10')
    p.add_argument('--messages', choices=MESSAGE_CHOICES, default='objects',
                   help='JointState objects, or serialised bytes as the graph nodes send')
    p.add_argument('--shutdown-check', action='store_true')
    p.add_argument('--quick', action='store_true')
    a = p.parse_args(argv)
    if a.role == 'ctrl':
        _controller(a.name, a.out, a.executor)
    elif a.role == 'plant':
        _plant(a.steps, a.warmup, a.executor)
    elif a.shutdown_check:
        for kind in EXECUTORS:
            for sig in (signal.SIGINT, signal.SIGTERM):
                print(kind, signal.Signals(sig).name, shutdown_check(kind, sig), flush=True)
    else:
        print(json.dumps(measure(a.steps, a.executor, qos=a.qos, messages=a.messages)),
              flush=True)


if __name__ == '__main__':
    main()

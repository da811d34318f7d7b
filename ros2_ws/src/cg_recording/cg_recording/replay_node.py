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
Replay a bag: republish its recorded (serialized) messages, timed or in lock-step with a consumer.

``replay BAG [--rate R] [--topics T ...] [--clock HZ] [--lockstep TOPIC] ...`` (``--help``): the
recorded bytes go out unchanged, with the QoS the original publishers offered. Timed: in log-time
order, spaced as recorded / ``--rate``, waiting for every subscriber's acknowledgement after each
``--ack-every`` messages of a topic. Lock-step: sample k+1 (the messages stamped t_{k+1}) goes out
once the consumer's answer on TOPIC stamped t_k is in. Exit codes: 0 replayed (also after
Ctrl-C); 2 bad input (option, bag, topic); 3 no subscriber / no lock-step consumer within
``--wait-timeout-s``; 4 lock-step: no answer within ``--lockstep-timeout-s``.
The ROS side is ``cg_recording.replay_player``. Details and the main use (a changed law re-run
on a recording): docs/recording-and-analysis.md, "Replay".
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path
import signal
import sys
import time

from cg_common.cli import OneLineParser
from cg_common.exit_codes import EXIT_BAD_INPUT
from cg_common.ros_node import graph_dds_defaults
from cg_recording.bag_reader import BagError
from cg_recording.fastdds_profile import fast_acknowledgements
from cg_recording.replay_bag import load_bag, Replay
from cg_recording.replay_player import (offered_profile, Player, ReplayError, ReplayResult,
                                        StopFlag, SUBSCRIBER_DEPTH)
import rclpy
from rclpy.signals import SignalHandlerOptions

__all__ = ['Replay', 'ReplayResult', 'load_bag', 'main', 'offered_profile', 'replay']

DEFAULT_ACK_EVERY = 100


def replay(bag: Path, *, rate: float | None = None, topics: list[str] | None = None,
           clock_hz: float = 0.0, wait_subscribers: int = 0, wait_timeout_s: float = 30.0,
           ack_every: int = DEFAULT_ACK_EVERY, lockstep: str | None = None,
           lockstep_timeout_s: float = 10.0, ahead: int = 1,
           args: list[str] | None = None) -> ReplayResult:
    """
    Republish ``bag`` (see module docstring); return what was sent and the exit code.

    ``rate`` None: 1.0 when timed, no time pacing in lock-step. Raises ``BagError`` for a bad bag
    or topic before anything is published. Best called in a process of its own (the ``replay``
    executable): Fast DDS reads its profile file once per process, so in a process that already
    used rclpy the 2 ms heartbeat is not applied and each acknowledgement round can take ~3 s.
    """
    content = load_bag(bag, topics, drop_clock=clock_hz > 0, stamped=lockstep is not None)
    for notice in content.notices:
        print(f'replay: notice: {notice}', file=sys.stderr)
    result = ReplayResult()
    stop = StopFlag()
    previous = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    player = None
    wall0 = time.monotonic()
    try:
        with fast_acknowledgements():
            graph_dds_defaults()
            try:
                rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
            except Exception as err:  # noqa: BLE001 - rcl's error for bad --ros-args
                raise ReplayError(f'cannot start ROS ({type(err).__name__}: '
                                  f'{str(err).splitlines()[0] if str(err) else err!r})',
                                  EXIT_BAD_INPUT) from err
            player = Player(content, clock_hz=clock_hz, ack_every=0 if lockstep else ack_every,
                            stop=stop, result=result)
        if lockstep:
            player.subscribe_answers(lockstep, wait_timeout_s)
        needed = max(wait_subscribers, 1 if lockstep else 0)
        if needed:
            player.wait_for_subscribers(needed, wait_timeout_s)
            time.sleep(0.5)  # let reliable matching settle both ways
        if not lockstep and rate == 0 and not stop:
            paced = (f'paced by acknowledgements (every {ack_every} messages of a topic)'
                     if ack_every else 'not paced at all (--ack-every 0)')
            print(f'replay: notice: --rate 0 is {paced}, not by processing: a subscriber slower '
                  'than that drops samples from its own queue; --lockstep TOPIC paces on a '
                  "consumer's answers", file=sys.stderr)
        wall0 = time.monotonic()
        if lockstep:
            player.play_lockstep(lockstep, rate or 0.0, lockstep_timeout_s, ahead)
        else:
            player.play_timed(1.0 if rate is None else rate)
        if not stop:
            player.finish()
    except ReplayError as err:
        result.code, result.error = err.code, str(err)
    finally:
        result.seconds = time.monotonic() - wall0
        result.interrupted = bool(stop)
        if player is not None:
            player.destroy()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return result


def _parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog='replay', description=__doc__.split('\n\n')[0])
    p.add_argument('bag', type=Path, help='bag directory or .mcap file')
    p.add_argument('--rate', type=float, default=None,
                   help='playback speed factor (0: as fast as possible; default 1, and no time '
                   'pacing with --lockstep)')
    p.add_argument('--topics', nargs='+', help='topics to replay (default: all)')
    p.add_argument('--clock', type=float, default=0.0, metavar='HZ',
                   help='publish /clock with the playback time at HZ')
    p.add_argument('--wait-subscribers', type=int, default=0, metavar='N',
                   help='start when every replayed topic has N subscribers')
    p.add_argument('--wait-timeout-s', type=float, default=30.0, metavar='S',
                   help='give up waiting for subscribers after S s (exit 3)')
    p.add_argument('--ack-every', type=int, default=DEFAULT_ACK_EVERY, metavar='N',
                   help='wait for every subscriber to acknowledge after every N messages of a '
                   f'topic (1-{SUBSCRIBER_DEPTH - 1}; 0: no flow control)')
    p.add_argument('--lockstep', metavar='TOPIC',
                   help="publish sample k+1 once TOPIC carries the consumer's answer stamped t_k")
    p.add_argument('--lockstep-timeout-s', type=float, default=10.0, metavar='S',
                   help='lock-step: a missing answer after S s is an error (exit 4)')
    p.add_argument('--ahead', type=int, default=1, metavar='N',
                   help='lock-step: up to N samples sent before their answers are in (1: strict '
                   f"lock-step; up to {SUBSCRIBER_DEPTH - 1}, below the consumer's queue depth)")
    return p


def _check(opts: argparse.Namespace) -> str | None:
    """Return the problem with the options, or None."""
    finite = math.isfinite
    if opts.rate is not None and not (finite(opts.rate) and opts.rate >= 0):
        return f'--rate must be a finite number >= 0 (0: as fast as possible); found {opts.rate}'
    if not (finite(opts.clock) and opts.clock >= 0):
        return f'--clock must be a finite rate >= 0 Hz (0: no /clock); found {opts.clock}'
    if opts.wait_subscribers < 0:
        return f'--wait-subscribers must be >= 0; found {opts.wait_subscribers}'
    if not (finite(opts.wait_timeout_s) and opts.wait_timeout_s >= 0):
        return f'--wait-timeout-s must be a finite time >= 0 s; found {opts.wait_timeout_s}'
    if not 0 <= opts.ack_every < SUBSCRIBER_DEPTH:
        return (f'--ack-every must be 0 (off) or 1-{SUBSCRIBER_DEPTH - 1}, below the '
                f"subscribers' queue depth; found {opts.ack_every}")
    if not (finite(opts.lockstep_timeout_s) and opts.lockstep_timeout_s > 0):
        return ('--lockstep-timeout-s must be a finite time > 0 s; found '
                f'{opts.lockstep_timeout_s}')
    if not 1 <= opts.ahead < SUBSCRIBER_DEPTH:
        return f'--ahead must be 1-{SUBSCRIBER_DEPTH - 1}; found {opts.ahead}'
    if opts.ahead > 1 and not opts.lockstep:
        return '--ahead applies to lock-step only; give --lockstep TOPIC'
    if opts.lockstep is not None and not opts.lockstep.startswith('/'):
        return ('--lockstep needs an absolute topic name such as /mrac/output; found '
                f'{opts.lockstep!r}')
    if opts.lockstep and opts.topics and opts.lockstep in opts.topics:
        return (f'--lockstep {opts.lockstep} is also a replayed topic; it must be the '
                "consumer's output")
    return None


def main(args: list[str] | None = None) -> int:
    """Entry point ``replay``; exit codes in the module docstring."""
    argv = list(sys.argv[1:] if args is None else args)
    ros_args: list[str] = []
    if '--ros-args' in argv:
        i = argv.index('--ros-args')
        argv, ros_args = argv[:i], argv[i:]
    opts = _parser().parse_args(argv)
    problem = _check(opts)
    if problem:
        print(f'replay: error: {problem}', file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        result = replay(opts.bag, rate=opts.rate, topics=opts.topics, clock_hz=opts.clock,
                        wait_subscribers=opts.wait_subscribers,
                        wait_timeout_s=opts.wait_timeout_s, ack_every=opts.ack_every,
                        lockstep=opts.lockstep, lockstep_timeout_s=opts.lockstep_timeout_s,
                        ahead=opts.ahead, args=['replay'] + ros_args)
    except BagError as err:
        print(f'replay: error: {err}', file=sys.stderr)
        return EXIT_BAD_INPUT
    if result.error:
        print(f'replay: error: {result.error}', file=sys.stderr)
    print(result.summary(), flush=True)
    return result.code


if __name__ == '__main__':
    sys.exit(main())

"""
Replay at full speed: flow-control cost and loss, and lock-step into a fresh MRAC node.

(By the replay's author.) Records one lock-step graph run (fig3_aft at 10 ms, ``--duration-s``
long, every graph topic), then

1. replays its five JointState topics at ``--rate 0`` with each ``--ack-every`` value into a
   probe process whose queues never drop (`cg_testing.probe`): wall time of the replay and
   messages lost (transport / the replay's own history);
2. replays /plant/state + /reference into a fresh ``mrac_node`` (the run's parameters) at
   ``--rate 0``, in strict lock-step and with ``--lockstep --ahead 200``: samples answered and
   the largest difference from the recorded /mrac/output.

Run::

    ./run.sh exec python bench/replay_rate.py [--duration-s 40] [--rounds 2]
"""
from __future__ import annotations

import argparse
from pathlib import Path
import re
import signal
import subprocess
import sys
import tempfile

from benchlib import ros_env  # noqa: E402
from cg_testing.probe import start_probe, stop_probe  # noqa: E402
from cg_testing.recording import graph_scenario, ros_executable, stop  # noqa: E402
import numpy as np  # noqa: E402

TOPICS = ['/plant/state', '/reference', '/plant/applied', '/baseline/output', '/mrac/output']


def _recorded(bag: Path) -> dict[str, list[bytes]]:
    from cg_recording.bag_reader import BagInfo, find_mcap, _read_records

    path = find_mcap(bag)
    out: dict[str, list[bytes]] = {t: [] for t in TOPICS}
    for topic, _, _, data in _read_records(path, BagInfo(bag, path, False)):
        if topic in out:
            out[topic].append(bytes(data))
    return out


def _by_stamp(messages: list[bytes]) -> dict[int, np.ndarray]:
    from cg_common.cdr_vector import decode_joint_state

    return {t: np.array(v) for t, _, v in map(decode_joint_state, messages)}


def _replay(bag: Path, *args: str) -> tuple[float, str]:
    proc = subprocess.run([ros_executable('cg_recording', 'replay'), str(bag), *args],
                          capture_output=True, text=True, timeout=1200)
    found = re.search(r'sent \d+ messages in ([0-9.]+) s', proc.stdout)
    if proc.returncode != 0 or not found:
        raise RuntimeError(f'replay failed ({proc.returncode}): {proc.stderr}')
    return float(found.group(1)), proc.stdout.strip()


def into_probe(bag: Path, work: Path, ack_every: int, want: dict[str, list[bytes]]):
    """Return (replay wall time s, messages lost) at --rate 0 with ``--ack-every``."""
    out = work / 'probe.pkl'
    probe = start_probe(out, TOPICS)
    try:
        seconds, _ = _replay(bag, '--topics', *TOPICS, '--rate', '0', '--wait-subscribers', '1',
                             '--ack-every', str(ack_every))
    finally:
        got = stop_probe(probe, out)
    return seconds, sum(len(want[t]) - len(got[t]) for t in TOPICS)


def into_mrac(bag: Path, work: Path, params: Path, args: list[str], want: dict[int, np.ndarray]):
    """Return (replay wall time s, samples answered, max abs difference from the recording)."""
    mrac = subprocess.Popen([ros_executable('cg_mrac', 'mrac_node'), '--ros-args', '-r',
                             '__node:=mrac', '--params-file', str(params)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out = work / 'answers.pkl'
    probe = None
    try:
        probe = start_probe(out, ['/mrac/output'], wait_publishers=True)
        seconds, _ = _replay(bag, '--topics', '/plant/state', '/reference',
                             '--wait-subscribers', '1', *args)
    finally:
        got = _by_stamp(stop_probe(probe, out)['/mrac/output']) if probe else {}
        stop(mrac, signal.SIGINT)
    common = [t for t in want if t in got]
    diff = max((float(np.max(np.abs(want[t] - got[t]))) for t in common), default=float('nan'))
    return seconds, len(got), diff


def main() -> int:
    """Print the two tables."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--duration-s', type=float, default=40.0, help='graph run length (s)')
    p.add_argument('--rounds', type=int, default=2)
    p.add_argument('--ack-every', type=int, nargs='+', default=[0, 25, 100, 500, 999])
    args = p.parse_args()
    ros_env()
    from cg_bringup.graph import build_params, write_params
    from cg_bringup.supervisor import run_graph

    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        scenario = graph_scenario().replace(duration_s=args.duration_s)
        bag = work / 'bag'
        if run_graph(scenario, record=bag, log_dir=work / 'logs', timeout_s=1200.0) != 0:
            raise SystemExit(f'graph run failed; logs in {work / "logs"}')
        want = _recorded(bag)
        n = len(_by_stamp(want['/mrac/output']))
        total = sum(map(len, want.values()))
        params = write_params(build_params(scenario=scenario), work / 'params.yaml')
        print(f'--rate 0, {len(TOPICS)} topics, {total} messages, into a never-dropping probe\n')
        print('| --ack-every | replay wall time (s) | messages lost |\n|---:|---:|---:|')
        for ack in args.ack_every:
            for _ in range(args.rounds):
                seconds, lost = into_probe(bag, work, ack, want)
                print(f'| {ack} | {seconds:.2f} | {lost} |', flush=True)
        print(f'\n/plant/state + /reference into a fresh mrac_node ({n} samples recorded)\n')
        print('| replay | wall time (s) | samples answered | max abs difference |')
        print('|---|---:|---:|---:|')
        recorded = _by_stamp(want['/mrac/output'])
        for label in (['--rate', '0'], ['--lockstep', '/mrac/output'],
                      ['--lockstep', '/mrac/output', '--ahead', '200']):
            for _ in range(args.rounds):
                seconds, answered, diff = into_mrac(bag, work, params, label, recorded)
                print(f'| `{" ".join(label)}` | {seconds:.2f} | {answered} of {n} | {diff:.3g} |',
                      flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""
Analysis: seconds to load and analyse a bag of 1 million messages vs rosbags merely reading it.

The bag is made once (cached under the temp dir) with the project's own writer
(``cg_recording.bag_writer.BagWriter``, rosbag2-compatible MCAP, zstd chunks): the in-process
simulation of ``fig3_aft`` (200 s at dt = 1 ms = 200,000 steps), each step written on the five
per-step JointState topics as the graph publishes them = 1,000,000 messages. The figure is the
wall time of ``python -m cg_analysis.analyse BAG --out DIR --no-fig2`` (a fresh process: imports,
reading, metrics, Figure 3-style plots); the reference is ``rosbags.highlevel.AnyReader``
iterating every message of the same bag (raw bytes, no deserialisation), in a fresh process too.

Run alone::

    ./run.sh exec python bench/bench_analysis.py [--messages 1000000]
"""
from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import time

from benchlib import print_table, Row
import numpy as np

__all__ = ['make_bag', 'rows', 'time_analyse', 'time_rosbags_read']

CACHE = Path(tempfile.gettempdir()) / 'cg_bench_cache'
TOPICS5 = ('/plant/state', '/plant/applied', '/reference', '/baseline/output', '/mrac/output')
TARGET_RATIO = 10.0  # analyse at most 10x slower than merely reading the bag (our target)


def _columns(res) -> dict[str, np.ndarray]:
    """Map each JointState field name to its time history in a SimResult (zeros if absent)."""
    n = len(res)
    zeros = np.zeros(n)
    return {'alpha': res.y_alpha, 'q': res.y_q, 'u': res.u, 'u_bl': res.u_bl, 'u_ad': res.u_ad,
            'alpha_true': res.alpha, 'q_true': res.q, 'cg_s': res.s, 'mrac_ok': zeros + 1.0,
            'r': res.r, 'y_ref': res.y_ref, 'integral': zeros, 'K_alpha': res.K_z[:, 0],
            'K_alphadot': res.K_z[:, 1], 'K_r': res.K_r, 'e_alpha': res.e[:, 0],
            'e_alphadot': res.e[:, 1], 'e_norm': res.e_norm,
            'in_deadzone': res.in_deadzone.astype(float),
            'projecting': res.projecting.astype(float), 'dead_zone': res.dead_zone}


def make_bag(messages: int = 1_000_000) -> tuple[Path, float]:
    """Return the cached bag of ``messages`` messages (made on first use) and seconds to make."""
    bag = CACHE / f'bag_{messages}'
    if (bag / 'metadata.yaml').is_file():
        return bag, math.nan
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from cg_recording.bag_writer import BagWriter
    from cg_sim.scenario import get_scenario
    from cg_sim.simulator import simulate
    from cg_common.interfaces import FIELDS
    t0 = time.perf_counter()
    steps = messages // len(TOPICS5)
    sc = get_scenario('fig3_aft')
    sc = sc.replace(duration_s=steps * sc.plant.dt_s)
    res = simulate(sc)
    cols = _columns(res)
    zeros = np.zeros(len(res))
    data = {t: np.column_stack([cols.get(f, zeros) for f in FIELDS[t]]).tolist()
            for t in TOPICS5}
    if bag.exists():
        shutil.rmtree(bag)
    CACHE.mkdir(parents=True, exist_ok=True)
    dt_ns = sc.plant.dt_ns
    msgs = {}
    for t in TOPICS5:
        m = JointState()
        m.name = list(FIELDS[t])
        msgs[t] = m
    with BagWriter(bag) as writer:
        for t in TOPICS5:
            writer.add_topic(t, 'sensor_msgs/msg/JointState')
        for k in range(steps):
            t_ns = k * dt_ns
            for t in TOPICS5:
                m = msgs[t]
                m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
                m.position = data[t][k]
                writer.write(t, serialize_message(m), t_ns, t_ns)
    return bag, time.perf_counter() - t0


_READ_SNIPPET = """
import sys, time
t0 = time.perf_counter()
from rosbags.highlevel import AnyReader
n = 0
with AnyReader([__import__("pathlib").Path(sys.argv[1])]) as r:
    for _c, _t, _raw in r.messages():
        n += 1
print(n, time.perf_counter() - t0)
"""


def time_rosbags_read(bag: Path) -> tuple[float, int]:
    """(wall seconds, messages) of a fresh process iterating ``bag`` with rosbags."""
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, '-c', _READ_SNIPPET, str(bag)], check=True,
                         capture_output=True, text=True).stdout.split()
    return time.perf_counter() - t0, int(out[0])


def time_analyse(bag: Path) -> tuple[float, int]:
    """(wall seconds, exit code) of ``python -m cg_analysis.analyse BAG --out DIR --no-fig2``."""
    out = Path(tempfile.mkdtemp(prefix='cg_bench_analyse_'))
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, '-m', 'cg_analysis.analyse', str(bag), '--out',
                           str(out), '--no-fig2'], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    shutil.rmtree(out, ignore_errors=True)
    if proc.returncode != 0:
        print(proc.stderr[-2000:], file=sys.stderr)
    return wall, proc.returncode


def rows(quick: bool = False, messages: int | None = None) -> list[Row]:
    """Row: analyse seconds vs rosbags reading seconds on the same bag (1M messages)."""
    messages = messages or (100_000 if quick else 1_000_000)
    bag, made_s = make_bag(messages)
    read_s, n = time_rosbags_read(bag)
    an_s, code = time_analyse(bag)
    size = sum(p.stat().st_size for p in bag.iterdir())
    made = f', made in {made_s:.0f} s' if not math.isnan(made_s) else ''
    return [Row(f'analyse a bag of {n:,} messages (s)', an_s, 'rosbags reading it (s)', read_s,
                f'<= {TARGET_RATIO:g}x reading', code == 0 and an_s <= TARGET_RATIO * read_s,
                f'exit {code}; bag {size / 1e6:.1f} MB by cg_recording.bag_writer{made}')]


def main(argv: list[str] | None = None) -> None:
    """Command line."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--messages', type=int, default=1_000_000)
    p.add_argument('--json', action='store_true', help='print the rows as JSON too')
    a = p.parse_args(argv)
    out = rows(messages=a.messages)
    print_table(out)
    if a.json:
        print(json.dumps([r.as_dict() for r in out]))


if __name__ == '__main__':
    os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
    main()

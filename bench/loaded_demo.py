"""
Whether a loaded machine's demo records every sample, with and without the writers' heartbeat.

    ./run.sh exec python bench/loaded_demo.py [--rounds N] [--busy K]

Starts K busy-looping processes (default 3, on this 2-core machine: the graph's processes get
CPU only in turns), then runs the demo (``cg_bringup.demo``, 4 s at dt 10 ms: two recorded graph
runs) N times with each of two Fast DDS profiles, alternating: the graph's
config/fastdds_graph.xml (50 ms writer heartbeat) and the same file without its data_writer
profile (Fast DDS's 3 s heartbeat). Per run it reads the samples each bag holds (the demo's
metrics.json) and the plant's end-of-run acknowledgement wait (its log). A bag that holds fewer
samples than the run stepped lost its end: a sample lost in transport held every later one back
until a repair that came after the writers had gone (docs/faults.md, "Samples lost on the way").
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import re
import subprocess
import sys
import tempfile

from cg_recording.fastdds_profile import without_writer_profiles

ROOT = Path(__file__).resolve().parents[1]
PROFILE = ROOT / 'ros2_ws' / 'src' / 'cg_bringup' / 'config' / 'fastdds_graph.xml'
VARS = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
STAMP = re.compile(r'\[(\d+\.\d+)\]')


def _without_writer_profile(path: Path) -> Path:
    """Write the graph's profile without its data_writer profile to ``path``."""
    path.write_text(without_writer_profiles(PROFILE.read_text()))
    return path


def _drain_s(plant_log: Path) -> float:
    """Wall time from 'run complete' to the summary line in a plant log (s)."""
    times = {}
    for line in plant_log.read_text().splitlines():
        for key in ('run complete', 'summary:'):
            if key in line and STAMP.search(line):
                times[key] = float(STAMP.search(line).group(1))
    return times.get('summary:', float('nan')) - times.get('run complete', float('nan'))


def one_demo(profile: Path, out: Path) -> dict:
    """Run the demo once with ``profile``; samples per bag and the plant drains."""
    env = dict(os.environ, **{v: str(profile) for v in VARS})
    proc = subprocess.run([sys.executable, '-m', 'cg_bringup.demo', '--duration-s', '4',
                           '--dt-s', '0.01', '--out', str(out), '--json',
                           str(out / 'metrics.json')],
                          env=env, capture_output=True, text=True, timeout=600)
    result = {'code': proc.returncode, 'samples': {}, 'drain_s': []}
    metrics = out / 'metrics.json'
    if metrics.is_file():
        for run in json.loads(metrics.read_text())['runs']:
            result['samples'][run['name']] = run.get('n_samples')
    for log in sorted(out.glob('*/logs/*/plant.log')):
        result['drain_s'].append(_drain_s(log))
    return result


def main(argv: list[str] | None = None) -> None:
    """Command line."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--rounds', type=int, default=5, help='demo runs per profile')
    p.add_argument('--busy', type=int, default=3, help='busy-looping processes alongside')
    a = p.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix='cg_bench_loaded_demo_'))
    profiles = {'graph profile (50 ms heartbeat)': PROFILE,
                'Fast DDS default heartbeat (3 s)': _without_writer_profile(tmp / 'no_hb.xml')}
    busy = [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(a.busy)]
    results: dict[str, list[dict]] = {name: [] for name in profiles}
    try:
        for i in range(a.rounds):
            for j, (name, profile) in enumerate(profiles.items()):
                r = one_demo(profile, tmp / f'{i}_{j}')
                results[name].append(r)
                print(f'round {i + 1} {name}: exit {r["code"]}, samples {r["samples"]}, '
                      f'drain {", ".join(f"{d:.2f}" for d in r["drain_s"])} s', flush=True)
    finally:
        for proc in busy:
            proc.kill()
            proc.wait()
    print(f'\n{a.busy} busy processes, {a.rounds} demo runs per profile (2 bags each, 400 steps)')
    for name, runs in results.items():
        short = [n for r in runs for n in r['samples'].values() if n is not None and n < 400]
        drains = sorted(d for r in runs for d in r['drain_s'])
        print(f'{name}: {sum(r["code"] != 0 for r in runs)} of {len(runs)} demos failed; '
              f'short bags: {len(short)} {sorted(short)}; plant drain '
              f'{drains[0]:.2f}-{drains[-1]:.2f} s' if drains else f'{name}: no runs')


if __name__ == '__main__':
    main()

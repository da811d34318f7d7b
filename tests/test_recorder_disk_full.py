"""The recorder on a full disk (issue 11.8): one line, exit 6, a complete and readable bag.

A real recorder process records the synthetic graph publisher (over DDS) into a 300 KiB tmpfs
until the disk is full. Needs ``mount -t tmpfs`` (root); skipped, saying why, where it is not
permitted.
"""
from __future__ import annotations

import os
from pathlib import Path
import subprocess

from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
import pytest
from recording_fixtures import ros_executable, run_publisher, start_recorder, wait_ready
from rosbags.rosbag2 import Reader
import yaml

from cg_bringup.bag_writer import RESERVE_NAME
from cg_bringup.recorder_node import EXIT_DISK_FULL
from cg_plant.interfaces import FIELDS

pytestmark = pytest.mark.graph

TMPFS_SIZE = '300k'


@pytest.fixture
def tiny_disk(tmp_path):
    """A 300 KiB tmpfs mounted at a temporary directory (unmounted afterwards)."""
    mnt = tmp_path / 'disk'
    mnt.mkdir()
    out = subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={TMPFS_SIZE}', 'tmpfs',
                          str(mnt)], capture_output=True, text=True)
    if out.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here ({(out.stderr or out.stdout).strip()}); '
                    'the disk-full test needs root')
    try:
        yield mnt
    finally:
        subprocess.run(['umount', '-l', str(mnt)], capture_output=True)


def test_disk_full_is_one_line_exit_6_and_a_readable_bag(tiny_disk: Path):
    bag = tiny_disk / 'bag'
    rec = start_recorder(bag)
    pub = None
    try:
        wait_ready()
        pub = run_publisher(30000, 1000.0)  # far more than fits
        log, _ = rec.communicate(timeout=120)  # the recorder stops by itself
    finally:
        if rec.poll() is None:
            rec.kill()
            rec.communicate()
        if pub is not None:
            pub.kill()
            pub.communicate(timeout=30)
    assert rec.returncode == EXIT_DISK_FULL == 6, log
    lines = [line for line in log.splitlines() if 'no space left' in line]
    assert len(lines) == 1, log
    assert f'no space left on {bag} after ' in lines[0]
    n = int(lines[0].split(' after ')[1].split()[0])
    assert n > 0
    assert 'Traceback' not in log and 'Errno' not in log, log

    assert sorted(p.name for p in bag.iterdir()) == ['bag_0.mcap', 'metadata.yaml']
    assert not (bag / RESERVE_NAME).exists()
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['message_count'] == n
    path = bag / 'bag_0.mcap'
    with open(path, 'rb') as f:
        reader = make_reader(f)
        assert reader.get_summary().statistics.message_count == n
        assert sum(1 for _ in reader.iter_messages()) == n
    with Reader(bag) as r:
        assert r.message_count == n
        assert sum(1 for _ in r.messages()) == n
    counts = {}
    for m in read_ros2_messages(str(path)):
        counts[m.channel.topic] = counts.get(m.channel.topic, 0) + 1
    assert sum(counts.values()) == n
    assert all(counts.get(t, 0) > 0 for t in FIELDS), counts
    # the disk was used: at most the reserve's margin is left over
    st = os.statvfs(tiny_disk)
    assert st.f_bavail * st.f_frsize < 64 * 1024


def test_no_space_to_start_is_one_line_and_exit_6(tiny_disk: Path):
    with open(tiny_disk / 'filler', 'wb', buffering=0) as f:  # fill the disk
        try:
            while True:
                f.write(b'\0' * 4096)
        except OSError:
            pass
    out = subprocess.run([ros_executable('cg_bringup', 'recorder'), '--ros-args', '-p',
                          f'output_dir:={tiny_disk / "bag"}'], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == EXIT_DISK_FULL, out.stderr
    assert f'recorder: no space left on {tiny_disk} to start the bag bag' in out.stderr
    assert 'Traceback' not in out.stderr and 'Errno' not in out.stderr
    assert not (tiny_disk / 'bag').exists()

"""The workspace is laid out as ROS users and CI expect."""
import configparser
from pathlib import Path
import re
import xml.etree.ElementTree as ET

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = sorted(p.parent.name for p in (ROOT / 'ros2_ws' / 'src').glob('*/package.xml'))


def test_readme_starts_with_the_two_commands_and_ci_runs_the_test_one():
    head = (ROOT / 'README.md').read_text().splitlines()[:8]
    assert './run.sh demo' in '\n'.join(head) and './run.sh test' in '\n'.join(head)
    ci = (ROOT / '.ci' / 'run').read_text()
    readme_cmd = next(line for line in head if line.startswith('./run.sh test'))
    assert readme_cmd in ci.splitlines()


def test_requirements_are_pinned():
    for line in (ROOT / 'requirements.txt').read_text().splitlines():
        line = line.split('#')[0].strip()
        if line:
            assert re.fullmatch(r'[A-Za-z0-9_.\-\[\],]+==[0-9][A-Za-z0-9.]*', line), line


@pytest.mark.parametrize('pkg', PACKAGES)
def test_package_is_a_proper_ament_python_package(pkg):
    src = ROOT / 'ros2_ws' / 'src' / pkg
    root = ET.parse(src / 'package.xml').getroot()
    assert root.get('format') == '3' and root.findtext('name') == pkg
    assert root.find('export/build_type').text == 'ament_python'
    deps = {e.text for e in root if e.tag.endswith('depend')}
    assert 'python3-numpy' in deps
    cfg = configparser.ConfigParser()
    cfg.read(src / 'setup.cfg')
    assert cfg['develop']['script_dir'] == f'$base/lib/{pkg}'
    assert cfg['install']['install_scripts'] == f'$base/lib/{pkg}'
    assert (src / 'resource' / pkg).exists()


@pytest.mark.parametrize('pkg', PACKAGES)
def test_every_console_script_is_installed_where_ros2_run_looks(pkg):
    setup_py = (ROOT / 'ros2_ws' / 'src' / pkg / 'setup.py').read_text()
    names = re.findall(r"'(\w+) = [\w.]+:\w+'", setup_py)  # none in a library-only package
    lib = ROOT / 'ros2_ws' / 'install' / pkg / 'lib' / pkg
    for name in names:
        assert (lib / name).exists(), f'{pkg}/{name} missing in {lib}'
    share = ROOT / 'ros2_ws' / 'install' / pkg / 'share'
    assert (share / 'ament_index' / 'resource_index' / 'packages' / pkg).exists()
    assert (share / pkg / 'package.xml').exists()


#: ROS glue: the nodes and the tools that talk to a running graph. Everything else is pure.
ROS_GLUE = {'recorder_ready', 'doc_tables', 'supervisor', 'demo', 'replay_player'}


def _is_glue(stem: str) -> bool:
    return stem.endswith('_node') or stem.startswith('ros_') or stem in ROS_GLUE


def test_pure_modules_never_import_rclpy():
    """Import every pure module in a fresh interpreter: rclpy must not come in, even indirectly."""
    import subprocess
    import sys
    pure = [f'{pkg}.{path.stem}' for pkg in PACKAGES
            for path in sorted((ROOT / 'ros2_ws' / 'src' / pkg / pkg).glob('*.py'))
            if path.stem != '__init__' and not _is_glue(path.stem)]
    assert len(pure) > 20
    code = ('import importlib, sys\n'
            f'for name in {pure!r}:\n'
            '    importlib.import_module(name)\n'
            '    assert "rclpy" not in sys.modules, name\n')
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]

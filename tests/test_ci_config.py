"""
The GitHub Actions workflows.

The pip job runs the README's test command; the ROS job tests the Docker image and records one
closed-loop run.
"""
from __future__ import annotations

from pathlib import Path
import re
import shutil
import subprocess

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
WORKFLOWS = ROOT / '.github' / 'workflows'


def readme_test_command() -> str:
    """Return the test command of the README's first bash block (comment stripped)."""
    block = re.search(r'```bash\n(.*?)```', (ROOT / 'README.md').read_text(), re.S).group(1)
    commands = [line.split('#', 1)[0].strip() for line in block.splitlines()]
    return next(c for c in commands if c.startswith('./run.sh test'))


def workflows() -> dict[str, dict]:
    """Return every workflow file, parsed."""
    files = sorted(WORKFLOWS.glob('*.yml')) + sorted(WORKFLOWS.glob('*.yaml'))
    assert files, f'no workflow in {WORKFLOWS}'
    return {f.name: yaml.safe_load(f.read_text()) for f in files}


def jobs() -> dict[str, dict]:
    """Return every job of every workflow."""
    out = {}
    for data in workflows().values():
        out.update(data['jobs'])
    return out


def runs(job: dict) -> list[str]:
    """Return the shell text of a job's run steps, whitespace-normalised, one entry per step."""
    return [' '.join(step['run'].split()) for step in job['steps'] if 'run' in step]


def uses(job: dict) -> list[str]:
    """Return the actions a job uses."""
    return [step['uses'] for step in job['steps'] if 'uses' in step]


def pip_job() -> dict:
    """Return the job that sets up Python with actions/setup-python."""
    found = [j for j in jobs().values()
             if any(u.startswith('actions/setup-python@') for u in uses(j))]
    assert len(found) == 1, 'expected exactly one job using actions/setup-python'
    return found[0]


def ros_job() -> dict:
    """Return the job that builds docker/Dockerfile."""
    found = [j for j in jobs().values() if any('docker/Dockerfile' in r for r in runs(j))]
    assert len(found) == 1, 'expected exactly one job building docker/Dockerfile'
    return found[0]


@pytest.mark.skipif(shutil.which('check-jsonschema') is None,
                    reason='check-jsonschema is not installed (pip path: requirements.txt)')
def test_workflows_validate_against_the_github_workflow_schema() -> None:
    files = [str(p) for p in sorted(WORKFLOWS.glob('*.y*ml'))]
    result = subprocess.run(['check-jsonschema', '--builtin-schema', 'vendor.github-workflows',
                             *files], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr


def test_workflows_trigger_on_push_and_pull_request() -> None:
    for name, data in workflows().items():
        triggers = data.get('on', data.get(True))  # YAML 1.1 reads a bare `on` as True
        assert 'push' in triggers and 'pull_request' in triggers, name


def test_pip_job_runs_exactly_the_readme_test_command_on_ubuntu_2404_python_312() -> None:
    job = pip_job()
    assert job['runs-on'] == 'ubuntu-24.04'
    setup = next(s for s in job['steps'] if s.get('uses', '').startswith('actions/setup-python'))
    assert str(setup['with']['python-version']) == '3.12'
    assert 'actions/checkout@v4' in uses(job)
    assert runs(job) == [readme_test_command()], runs(job)


def test_ros_job_builds_the_image_runs_colcon_test_and_a_recorded_run() -> None:
    job = ros_job()
    assert job['runs-on'] == 'ubuntu-24.04'
    text = '\n'.join(runs(job))
    assert re.search(r'docker build -f docker/Dockerfile --target build -t (\S+) \.', text)
    assert 'python3 -m colcon test ' in text
    assert 'python3 -m colcon test-result --verbose' in text
    compose_file = re.search(r'docker compose -f (\S+) up ', text).group(1)
    assert (ROOT / compose_file).is_file()
    assert '--exit-code-from plant' in text
    bag = job['env']['CG_BAG']
    assert 'ros2 bag info "/bags/$CG_BAG"' in text and bag
    compose = yaml.safe_load((ROOT / compose_file).read_text())
    recorder = ' '.join(compose['services']['recorder']['command'].split())
    assert 'output_dir:=/bags/${CG_BAG:-' in recorder


def test_ci_colcon_test_command_is_the_compose_tests_service_command() -> None:
    compose = yaml.safe_load((ROOT / 'docker' / 'compose.yaml').read_text())
    service = ' '.join(compose['services']['tests']['command'].split())
    text = '\n'.join(runs(ros_job()))
    inner = re.search(r'bash -c "(.*?)"', service).group(1)
    assert inner in text, (inner, text)

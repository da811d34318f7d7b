"""
The layout docs/design.md states: one direction of dependencies, declared, balanced.

Also: no module above ``MAX_LINES`` without its reason in its docstring; a package's tests import
only what its package.xml declares; bench/ does not import from tests/; one tmpfs helper.
"""
from __future__ import annotations

import ast
from pathlib import Path
import re
import xml.etree.ElementTree as ET

import pytest

SRC = Path(__file__).resolve().parents[1] / 'ros2_ws' / 'src'
PACKAGES = sorted(p.parent.name for p in SRC.glob('*/package.xml'))
#: The order docs/design.md draws: a package imports only packages to its left.
ORDER = ('cg_common', 'cg_plant', 'cg_baseline', 'cg_mrac', 'cg_sim', 'cg_recording',
         'cg_analysis', 'cg_bringup', 'cg_testing')
#: Modules that are pure numerics (numpy/scipy) and must never import rclpy.
ROS_FREE_PACKAGES = ('cg_sim', 'cg_analysis')


def _modules(pkg: str) -> list[Path]:
    return sorted((SRC / pkg / pkg).glob('*.py'))


def _imports(path: Path) -> set[str]:
    """Top-level names of every module ``path`` imports, at any depth (also inside functions)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name.split('.')[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split('.')[0])
    return out


def _lines(pkg: str) -> int:
    return sum(len(p.read_text().splitlines()) for p in _modules(pkg))


def test_every_package_is_in_the_documented_order():
    assert sorted(ORDER) == PACKAGES


@pytest.mark.parametrize('pkg', ORDER)
def test_a_package_imports_only_packages_below_it_and_declares_them(pkg):
    below = set(ORDER[:ORDER.index(pkg)])
    declared = {e.text for e in ET.parse(SRC / pkg / 'package.xml').getroot()
                if e.tag == 'exec_depend'}
    for path in _modules(pkg):
        used = {m for m in _imports(path) if m.startswith('cg_')} - {pkg}
        assert used <= below, f'{path.relative_to(SRC)} imports {sorted(used - below)}, which ' \
            f'{pkg} must not depend on (docs/design.md: dependencies point one way)'
        assert used <= declared, f'{path.relative_to(SRC)} imports {sorted(used - declared)}, ' \
            f'not an exec_depend of {pkg}/package.xml'


@pytest.mark.parametrize('pkg', ROS_FREE_PACKAGES)
def test_simulation_and_analysis_never_import_rclpy(pkg):
    for path in _modules(pkg):
        assert 'rclpy' not in _imports(path), f'{path.relative_to(SRC)} imports rclpy'


def test_no_package_holds_much_more_than_a_third_of_the_code():
    lines = {pkg: _lines(pkg) for pkg in PACKAGES}
    total = sum(lines.values())
    worst = max(lines, key=lines.get)
    assert lines[worst] <= 0.36 * total, f'{worst}: {lines[worst]} of {total} lines'


def _console_scripts(pkg: str) -> dict[str, str]:
    """Return executable -> 'module:function' from ``pkg``'s setup.py (read, not run)."""
    for node in ast.walk(ast.parse((SRC / pkg / 'setup.py').read_text())):
        if isinstance(node, ast.keyword) and node.arg == 'entry_points':
            scripts = ast.literal_eval(node.value).get('console_scripts', [])
            return dict((part.strip() for part in line.split('=', 1)) for line in scripts)
    return {}


def _defines_main(path: Path) -> bool:
    return any(isinstance(node, ast.FunctionDef) and node.name == 'main'
               for node in ast.parse(path.read_text()).body)


@pytest.mark.parametrize('pkg', ORDER)
def test_every_console_script_is_the_main_of_a_module_of_its_own_package(pkg):
    for exe, target in _console_scripts(pkg).items():
        module, _, function = target.partition(':')
        parts = module.split('.')
        assert len(parts) == 2 and parts[0] == pkg and function == 'main', \
            f'{pkg}/setup.py: {exe} = {target}; expected {pkg}.<module>:main'
        path = SRC / pkg / pkg / f'{parts[1]}.py'
        assert path.is_file(), f'{pkg}/setup.py: {exe} = {target}: no {path.relative_to(SRC)}'
        assert _defines_main(path), f'{path.relative_to(SRC)} defines no main() ({exe})'


def _docstrings(tree: ast.AST) -> set[int]:
    """Return the ids of the docstring nodes of a module, its classes and functions."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                out.add(id(body[0].value))
    return out


def _named_modules(path: Path) -> set[str]:
    """Return every 'cg_<pkg>.<module>' of ros2_ws/src that a string in ``path``'s code names."""
    tree = ast.parse(path.read_text())
    skip = _docstrings(tree)
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip:
            for pkg, mod in re.findall(r'\b(cg_[a-z]+)\.([a-z_]\w*)', node.value):
                if pkg in PACKAGES and ((SRC / pkg / pkg / f'{mod}.py').is_file()
                                        or (SRC / pkg / pkg / mod).is_dir()):
                    found.add(f'{pkg}.{mod}')
    return found


@pytest.mark.parametrize('pkg', ORDER)
def test_no_module_names_a_higher_packages_module_in_a_string(pkg):
    """An import by name (importlib, an entry-point table) is a dependency no import check sees."""
    above = set(ORDER[ORDER.index(pkg) + 1:])
    for path in _modules(pkg):
        named = {m for m in _named_modules(path) if m.split('.')[0] in above}
        assert not named, f'{path.relative_to(SRC)} names {sorted(named)} of a package above ' \
            f'{pkg} (docs/design.md: dependencies point one way)'


# ---- module size: one module, one job a reader can hold ---------------------------------------

ROOT = SRC.parents[1]
#: Lines a module may have before it needs a reason to be kept whole.
MAX_LINES = 400
#: How a module above ``MAX_LINES`` says in its docstring why it is one module.
REASON = 'Over 400 lines: '


def _python_files() -> list[Path]:
    files = list(SRC.glob('*/*/*.py'))  # each package's modules, test/ and launch/
    files += sorted((ROOT / 'tests').glob('*.py')) + sorted((ROOT / 'bench').glob('*.py'))
    return sorted(files)


def _line_count(path: Path) -> int:
    return len(path.read_text(encoding='utf-8').splitlines())


def _docstring(path: Path) -> str:
    return ast.get_docstring(ast.parse(path.read_text(encoding='utf-8'))) or ''


def test_no_module_is_over_the_size_limit_without_a_reason():
    """A module above MAX_LINES states in its docstring why it is one module (``REASON``)."""
    over = {str(p.relative_to(ROOT)): _line_count(p) for p in _python_files()
            if _line_count(p) > MAX_LINES}
    unexplained = {p: n for p, n in over.items()
                   if not any(line.startswith(REASON) and len(line) > len(REASON) + 10
                              for line in _docstring(ROOT / p).splitlines())}
    assert not unexplained, (f'modules above {MAX_LINES} lines: split them, or say in the module '
                             f'docstring why each is one module ({REASON!r}...): {unexplained}')


def test_a_module_within_the_limit_gives_no_size_reason():
    """A reason left behind after a split is stale: the module must drop it."""
    stale = [str(p.relative_to(ROOT)) for p in _python_files()
             if _line_count(p) <= MAX_LINES and REASON in _docstring(p)]
    assert not stale, f'within {MAX_LINES} lines, drop the {REASON!r} line: {stale}'


# ---- what tests/ and bench/ may import ----------------------------------------------------------

def test_bench_does_not_import_from_tests():
    """bench/ shares code with the tests through cg_testing or bench/benchlib.py, not tests/."""
    helpers = {p.stem for p in (ROOT / 'tests').glob('*.py')}
    for path in sorted((ROOT / 'bench').glob('*.py')):
        text = path.read_text(encoding='utf-8')
        used = _imports(path) & (helpers | {'tests'})
        assert not used, f'{path.relative_to(ROOT)} imports {sorted(used)} from tests/'
        assert "'tests'" not in text and '"tests"' not in text, (
            f'{path.relative_to(ROOT)} puts tests/ on its path')


def test_package_tests_import_only_their_package_and_its_dependencies():
    """A package's test/ runs under ``colcon test`` alone: only what package.xml declares."""
    for pkg in PACKAGES:
        root = ET.parse(SRC / pkg / 'package.xml').getroot()
        declared = {e.text for e in root if e.tag in ('exec_depend', 'depend', 'test_depend')}
        local = {p.stem for p in (SRC / pkg / 'test').glob('*.py')}
        for path in sorted((SRC / pkg / 'test').glob('*.py')):
            used = {m for m in _imports(path) if m.startswith('cg_')} - {pkg} - local
            assert used <= declared, (f'{path.relative_to(SRC)} imports {sorted(used - declared)}'
                                      f', not a dependency of {pkg}/package.xml')


def test_disk_full_tests_mount_their_tmpfs_through_cg_testing():
    """One tmpfs helper (cg_testing.tmpfs): no other module runs mount -t tmpfs itself."""
    needle = "'mount', '-t', " + "'tmpfs'"
    for path in _python_files():
        if path.is_relative_to(SRC / 'cg_testing'):  # the helper and its own tests
            continue
        text = path.read_text(encoding='utf-8')
        assert needle not in text, f'{path.relative_to(ROOT)} mounts a tmpfs'

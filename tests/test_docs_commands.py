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
Every command in README.md and docs/*.md runs as written, or at least resolves (issue 11).

Commands are taken from fenced shell blocks (``bash``, ``sh``, ``shell``, ``console``, or no
language when the first line starts with a command), from inline code spans that start with
``./run.sh``, ``ros2``, ``docker``, ``python -m`` or a workspace executable (resolved, not
parse-checked: a span is often a fragment such as `study headline`), and from fenced
``python`` blocks. Continuation lines are joined, comments dropped, ``&&``/``;``/``|``/``&``
lists split, ``$(...)`` substitutions checked as commands of their own, heredocs kept with
their command; ``cd`` is followed within a block. Whatever the docs hold, each command is:

Run (on the ``./run.sh`` PATH, in a temporary directory, so outputs land there):
    - ``EXE --help`` once for every command-line tool the docs name (supervisor, analyse, study,
      paper_repro, replay, demo, ...), through ``./run.sh exec`` as the README writes them
      (``./run.sh exec paper_repro`` of the results table: its full run takes 27 s here);
    - every ``supervisor`` command without placeholders, with ``--duration-s 0.3`` (a real
      graph run; ``--record`` into the temporary directory): exit 0;
    - every ``analyse --sim`` command without bags, with ``--duration-s 2``: exit 0;
    - ``./run.sh shell``: the workspace's executables are on its PATH.
    The full runs (the demo, paper_repro's 27 s, a study, a 200 s graph run) are too long here:
    they are parse-checked instead.
Parse-checked (the real executable or module runs up to the end of its own argparse
``parse_args``, then stops: the options and their types must be accepted):
    every command of a workspace command-line tool, ``python -m cg_bringup.X``, ``./run.sh
    demo``, and ``python SCRIPT`` for scripts that use argparse (bench/), unless it holds a
    placeholder (``<stamp>``, ``...``, ``BAG``, ``[--opt]``).
Resolve-only (what the command names must exist; nothing runs):
    - ``ros2 run PKG EXE``: the executable is installed in ``install/PKG/lib/PKG/``; ``-p``
      names are parameters that node declares; ``--params-file`` exists;
    - ``ros2 launch PKG FILE``: the launch file is installed and every ``name:=value`` is one
      of its launch arguments; ``ros2 param``/``service``/``topic``/``pkg``: the node, its
      parameter, service, service type, topic or package exists; ``ros2 bag``: a known verb.
      (No ros2cli / launch here: they need a full ROS install.)
    - ``docker build``/``compose``: the Dockerfile and its ``--target`` stage, the compose file
      and the services named (no engine here); ``rosdep``, ``sudo``, ``apt-get``, ``pip
      install``, ``source /opt/ros/...``: not run (they change the machine or need ROS);
    - ``./run.sh test`` (the suite itself), ``setup``: the sub-command exists;
    - system tools (git, tar, cp, patch, ...): on PATH; ``python -m MOD``: importable;
    - fenced ``python`` blocks and ``python -`` heredocs: compile, and every import resolves.
Every command: a path argument into the clone (``docker/...``, ``bench/...``, ``ros2_ws/...``)
exists, and no absolute path points into another checkout of this repository (it does not
exist on a fresh clone). A command word that is none of the above
fails the test: a doc that names an executable or file that does not exist is caught.

Over 400 lines: one harness: every documented command, resolved or run.
"""
from __future__ import annotations

import ast
from dataclasses import dataclass, field
import importlib
import importlib.util
import json
import os
from pathlib import Path
import re
import shlex
import shutil
import subprocess
import sys
import textwrap

from cg_bringup.graph import NODE_PARAMETERS, NODES, RECORDER
from cg_common.interfaces import NODE_NAMES, TOPICS
from cg_common.settings import setting_specs
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
WS = ROOT / 'ros2_ws'
INSTALL = WS / 'install'
RUN_SH = ROOT / 'run.sh'
DOCS = [ROOT / 'README.md', *sorted((ROOT / 'docs').glob('*.md'))]

SHELL_LANGS = {'bash', 'sh', 'shell', 'console', 'zsh'}
#: Commands that change the machine or need a full ROS install: named, never run or resolved.
NOT_HERE = {'sudo', 'apt-get', 'apt', 'rosdep', 'pip', 'pip3'}
SHELL_BUILTINS = {'export', 'kill', 'echo', 'set', 'unset', 'wait', 'true', 'false', 'exit',
                  'read', 'trap', 'type', 'command', 'alias', 'fg', 'bg', 'jobs'}
#: Absolute paths a doc may name (system or scratch directories, present on any machine, and
#: /cg_mrac, the clone inside the Docker image).
SYSTEM_DIRS = {'tmp', 'opt', 'dev', 'etc', 'usr', 'proc', 'var', 'home', 'root', 'bin', 'sys',
               'mnt', 'run', 'srv', 'cg_mrac'}
ROS2_VERBS = {'run', 'launch', 'param', 'service', 'topic', 'bag', 'pkg', 'node', 'interface',
              'doctor', 'action', 'daemon', 'lifecycle', 'multicast', 'wtf'}
BAG_VERBS = {'info', 'play', 'record', 'reindex', 'list', 'convert', 'burst'}
PARAM_VERBS = {'list', 'describe', 'set', 'get', 'dump', 'delete', 'load'}
PLACEHOLDER = re.compile(r'«|\.\.\.|^[A-Z][A-Z_]*$')


# --- extraction --------------------------------------------------------------------------------

@dataclass
class Command:
    """One simple command of a doc (words after shell splitting) and where it was found."""

    doc: str
    line: int
    text: str
    words: list[str]
    cwd: Path | None = ROOT
    heredoc: str | None = None
    inputs: list[str] = field(default_factory=list)
    #: An inline code span: often a fragment (`study headline`), so resolved, not parse-checked.
    inline: bool = False

    @property
    def where(self) -> str:
        return f'{self.doc}:{self.line}: {self.text}'


@dataclass
class PythonBlock:
    """A fenced python block or a ``python -`` heredoc."""

    doc: str
    line: int
    source: str


def _looks_like_command(line: str) -> bool:
    words = line.split()
    if not words:
        return False
    first = words[0]
    return (first.startswith('./') or first in _known_words()
            or re.fullmatch(r'[A-Z_]+=\S*', first) is not None)


def _known_words() -> set[str]:
    return ({'ros2', 'docker', 'python', 'python3', 'cd', 'git', 'cp', 'mv', 'export', 'source',
             '.', 'colcon'} | NOT_HERE | set(_workspace_executables()))


def _workspace_executables() -> dict[str, Path]:
    """Map executable name -> path for ``install/<pkg>/lib/<pkg>/*`` (what run.sh puts on PATH)."""
    out: dict[str, Path] = {}
    for prefix in sorted(INSTALL.glob('*/')):
        for exe in sorted((prefix / 'lib' / prefix.name).glob('*')):
            if exe.is_file() and os.access(exe, os.X_OK):
                out.setdefault(exe.name, exe)
    return out


def _mark_placeholders(text: str) -> str:
    """``<stamp>`` -> ``«stamp»``, an optional ``[--opt X]`` / ``[BAG ...]`` -> ``«opt»``."""
    text = re.sub(r'<([\w.-]+)>', r'«\1»', text)
    return re.sub(r'\[(?=[-A-Z])[^\[\]\'"]*\]', '«opt»', text)


def _split(text: str) -> list[list[str]]:
    """Shell words of ``text`` as simple commands (split on ``&& || ; | & ( )``); raises."""
    lex = shlex.shlex(_mark_placeholders(text), posix=True, punctuation_chars=True)
    lex.whitespace_split = True
    lex.commenters = '#'
    out: list[list[str]] = [[]]
    for token in lex:
        if token in ('&&', '||', ';', '|', '&', '(', ')', ';;'):
            out.append([])
        else:
            out[-1].append(token)
    return [c for c in out if c]


def _commands_of(doc: str, line: int, text: str, cwd: Path | None,
                 heredoc: str | None = None) -> tuple[list[Command], Path | None]:
    """Split one shell line into Commands; follow ``cd``; return them and the new cwd."""
    out = []
    try:
        simple = _split(text)
    except ValueError as err:
        return [Command(doc, line, text, ['<unparsable>', str(err)], cwd)], cwd
    for sub in re.findall(r'\$\(([^()]*)\)', _mark_placeholders(text)):
        out += _commands_of(doc, line, sub, cwd)[0]
    subshell = text.lstrip().startswith('(')
    outer = cwd
    for words in simple:
        words, inputs = _drop_redirections(words)
        cmd = Command(doc, line, text, words, cwd, heredoc, inputs)
        out.append(cmd)
        if words and words[0] == 'cd' and len(words) == 2:
            cwd = _cd(cwd, words[1])
    return out, (outer if subshell else cwd)


def _drop_redirections(words: list[str]) -> tuple[list[str], list[str]]:
    """Remove ``> out``, ``2> err``, ``>& 1``, ``< in``; return the words and the input files."""
    kept: list[str] = []
    inputs: list[str] = []
    skip = None
    for w in words:
        if skip is not None:
            if skip == '<':
                inputs.append(w)
            skip = None
        elif w in ('>', '>>', '<', '>&', '&>', '<<<'):
            skip = w
            if kept and re.fullmatch(r'\d', kept[-1]):
                kept.pop()  # the fd of "2> err" (shlex splits it off)
        else:
            kept.append(w)
    return kept, inputs


def _cd(cwd: Path | None, target: str) -> Path | None:
    if cwd is None or '$' in target or target.startswith('~'):
        return None
    path = (cwd / target) if not target.startswith('/') else Path(target)
    return path.resolve() if path.is_dir() and str(path.resolve()).startswith(str(ROOT)) \
        else None


def extract(path: Path) -> tuple[list[Command], list[PythonBlock]]:
    """Every command and python block of one markdown file."""
    doc = str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)
    lines = path.read_text(encoding='utf-8').splitlines()
    commands: list[Command] = []
    blocks: list[PythonBlock] = []
    i = 0
    while i < len(lines):
        fence = re.match(r'^\s*(```|~~~)\s*([\w+-]*)', lines[i])
        if not fence:
            for span in re.findall(r'`([^`]+)`', lines[i]):
                if _inline_command(span):
                    for cmd in _commands_of(doc, i + 1, span, ROOT)[0]:
                        cmd.inline = True
                        commands.append(cmd)
            i += 1
            continue
        lang, start = fence.group(2).lower(), i + 1
        end = start
        while end < len(lines) and not lines[end].strip().startswith(fence.group(1)):
            end += 1
        body = lines[start:end]
        i = end + 1
        if lang == 'python':
            blocks.append(PythonBlock(doc, start + 1, '\n'.join(body)))
            continue
        first = next((b for b in body if b.strip() and not b.lstrip().startswith('#')), '')
        if lang not in SHELL_LANGS and not (lang == '' and _looks_like_command(first.strip())):
            continue
        commands += _shell_block(doc, start, body, blocks)
    return commands, blocks


def _shell_block(doc: str, start: int, body: list[str],
                 blocks: list[PythonBlock]) -> list[Command]:
    out: list[Command] = []
    cwd: Path | None = ROOT
    j = 0
    while j < len(body):
        number, text = start + j + 1, body[j]
        while j + 1 < len(body) and (text.rstrip().endswith('\\')
                                     or body[j + 1].lstrip().startswith('-')):
            # a continuation: after a backslash, or a wrapped synopsis line ("    --out DIR")
            j += 1
            text = text.rstrip().rstrip('\\') + ' ' + body[j].strip()
        j += 1
        heredoc = None
        marker = re.search(r"<<-?\s*(['\"]?)(\w+)\1", text)
        if marker:
            doc_lines = []
            while j < len(body) and body[j].strip() != marker.group(2):
                doc_lines.append(body[j])
                j += 1
            j += 1
            heredoc = '\n'.join(doc_lines)
            text = text[:marker.start()] + text[marker.end():]
            blocks.append(PythonBlock(doc, number + 1, heredoc))
        if not text.strip() or text.lstrip().startswith('#'):
            continue
        found, cwd = _commands_of(doc, number, text, cwd, heredoc)
        out += found
    return out


def _inline_command(span: str) -> bool:
    words = span.split()
    if len(words) < 2 and words[:1] != ['./run.sh']:
        return False
    if words[0] in ('./run.sh', 'ros2', 'docker'):
        return True
    if words[0] in ('python', 'python3') and words[1] == '-m':
        return True
    return words[0] in _workspace_executables()


def all_commands() -> tuple[list[Command], list[PythonBlock]]:
    commands, blocks = [], []
    for path in DOCS:
        c, b = extract(path)
        commands += c
        blocks += b
    return commands, blocks


# --- what the workspace offers -----------------------------------------------------------------

def run_sh_path() -> str:
    """PATH as ``./run.sh exec`` sets it (the workspace's lib/<pkg>/ first)."""
    dirs = [str(p / 'lib' / p.name) for p in sorted(INSTALL.glob('*/'))
            if (p / 'lib' / p.name).is_dir()]
    return os.pathsep.join(dirs + [os.environ.get('PATH', '')])


def node_executables() -> dict[str, str]:
    """Map executable -> node name for the graph's nodes and the recorder (no argparse)."""
    return {s.executable: s.name for s in (*NODES, RECORDER)}


def node_parameter_names(node: str) -> set[str]:
    names = {'use_sim_time'}
    for cls in NODE_PARAMETERS.get(node, ()):
        names |= set(setting_specs(cls))
    return names


def run_sh_subcommands() -> set[str]:
    text = RUN_SH.read_text(encoding='utf-8')
    body = text[text.index('case "$cmd" in'):]
    return set(re.findall(r'^\s*([a-z][a-z0-9-]*)\)', body, re.MULTILINE))


def launch_arguments(launch_file: Path) -> set[str] | None:
    """Return the launch arguments ``launch_file`` declares in its source, or None if unknown."""
    tree = ast.parse(launch_file.read_text(encoding='utf-8'))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Dict) and any(
                isinstance(t, ast.Name) and 'ARG' in t.id.upper() for t in node.targets):
            names |= {k.value for k in node.value.keys if isinstance(k, ast.Constant)}
        if isinstance(node, ast.Call) and getattr(node.func, 'id', getattr(
                node.func, 'attr', '')) == 'DeclareLaunchArgument' and node.args and \
                isinstance(node.args[0], ast.Constant):
            names.add(node.args[0].value)
    return names or None


def _has_placeholder(words: list[str]) -> bool:
    return any(PLACEHOLDER.search(w) for w in words)


def _option_value(words: list[str], option: str) -> str | None:
    for k, w in enumerate(words):
        if w == option and k + 1 < len(words):
            return words[k + 1]
        if w.startswith(option + '='):
            return w.split('=', 1)[1]
    return None


# --- checks (resolve) --------------------------------------------------------------------------

def check_paths(cmd: Command, problems: list[str]) -> None:
    """Paths into the clone exist; no absolute path points into another checkout."""
    tracked = _tracked_top(cmd.cwd) if cmd.cwd is not None else set()
    values = [w.split(':=', 1)[-1].split('=', 1)[-1] if w.startswith('-') or ':=' in w else w
              for w in cmd.words[1:]] + cmd.inputs
    for value in values:
        if not value or any(c in value for c in '$*«{}[]') or '://' in value:
            continue
        if value.startswith('/'):
            parts = value.strip('/').split('/')
            inside = value.startswith(str(ROOT) + '/')
            if not inside and parts[0] not in SYSTEM_DIRS and any(
                    '/'.join(parts[k:]) in _tracked_paths() for k in range(1, len(parts))):
                problems.append(f'absolute path {value!r} points into another checkout (not '
                                'there on a fresh clone): use a path relative to the clone')
            continue
        head = value.split('/')[0]
        if cmd.cwd is not None and head in tracked and not (cmd.cwd / value).exists():
            problems.append(f'{value!r} does not exist (relative to '
                            f'{cmd.cwd.relative_to(ROOT) if cmd.cwd != ROOT else "the clone"})')


def _tracked_paths() -> set[str]:
    """Every tracked file and directory of the clone (relative paths)."""
    out = set()
    for f in _git_files():
        parts = f.split('/')
        out |= {'/'.join(parts[:k]) for k in range(1, len(parts) + 1)}
    return out


def _tracked_top(cwd: Path) -> set[str]:
    files = _git_files()
    rel = '' if cwd == ROOT else str(cwd.relative_to(ROOT)) + '/'
    return {f[len(rel):].split('/')[0] for f in files if f.startswith(rel)}


_GIT_FILES: list[str] = []


def _git_files() -> list[str]:
    if not _GIT_FILES:
        done = subprocess.run(['git', 'ls-files'], cwd=ROOT, capture_output=True, text=True)
        _GIT_FILES.extend(done.stdout.split() if done.returncode == 0 else
                          [str(p.relative_to(ROOT)) for p in ROOT.iterdir()])
    return _GIT_FILES


def check(cmd: Command, problems: list[str], parse: list) -> None:
    """Resolve ``cmd`` (adds to ``problems``); commands to parse-check go to ``parse``."""
    words = list(cmd.words)
    while words and re.fullmatch(r'[A-Za-z_][A-Za-z0-9_]*=.*', words[0]):
        words.pop(0)  # VAR=value prefix or a plain assignment
    if not words:
        return
    if words[0] == '<unparsable>':
        problems.append(f'cannot split the command: {words[1]}')
        return
    check_paths(Command(cmd.doc, cmd.line, cmd.text, words, cmd.cwd, cmd.heredoc, cmd.inputs),
                problems)
    _check_words(cmd, words, problems, parse)


def _check_words(cmd: Command, words: list[str], problems: list[str], parse: list) -> None:
    exe = words[0].strip('"')
    exes = _workspace_executables()
    if exe == './run.sh' or exe.endswith('/run.sh'):
        _check_run_sh(cmd, words, problems, parse)
    elif exe == 'ros2':
        _check_ros2(words, problems, parse)
    elif exe == 'docker':
        _check_docker(cmd, words, problems, parse)
    elif re.fullmatch(r'python3?(\.\d+)?', Path(exe).name):
        _check_python(cmd, words, problems, parse)
    elif Path(exe).name in exes and ('/' not in exe or (cmd.cwd or ROOT).joinpath(exe).exists()):
        _check_workspace_exe(Path(exe).name, words[1:], problems, parse)
    elif exe in ('cd',):
        if len(words) > 1 and cmd.cwd is not None and not words[1].startswith(('/', '$', '~')) \
                and not (cmd.cwd / words[1]).is_dir():
            problems.append(f'cd {words[1]}: no such directory')
    elif exe in ('source', '.'):
        target = words[1] if len(words) > 1 else ''
        if not target.startswith('/opt/ros') and '$' not in target and cmd.cwd is not None \
                and not (cmd.cwd / target).exists() and not target.startswith('install/'):
            problems.append(f'source {target}: no such file')
    elif exe in NOT_HERE or exe.endswith(('/pip', '/pip3')) or exe in SHELL_BUILTINS:
        pass  # named only: changes the machine / needs ROS, or a shell builtin
    elif exe in ('colcon',):
        pass  # the full-install spelling of `python3 -m colcon`
    elif shutil.which(exe, path=run_sh_path()) is None:
        problems.append(f'{exe!r} is not an executable of the workspace, a system tool or a '
                        'known command (a typo, or a tool that no longer exists?)')


def _check_run_sh(cmd: Command, words: list[str], problems: list[str], parse: list) -> None:
    sub = words[1] if len(words) > 1 else 'help'
    if sub not in run_sh_subcommands() | {'help'}:
        problems.append(f'./run.sh has no sub-command {sub!r} (it has '
                        f'{sorted(run_sh_subcommands())})')
    elif sub == 'exec' and len(words) > 2:
        if PLACEHOLDER.search(words[2]):
            return
        _check_words(cmd, words[2:], problems, parse)
    elif sub == 'demo':
        parse.append(('module', 'cg_bringup.demo', words[2:]))


def _check_workspace_exe(name: str, args: list[str], problems: list[str], parse: list) -> None:
    nodes = node_executables()
    if name in nodes:
        _check_ros_args(nodes[name], args, problems)
    elif not _has_placeholder(args):
        parse.append(('exe', str(_workspace_executables()[name]), args))


def _check_ros_args(node: str, args: list[str], problems: list[str]) -> None:
    renamed = [a.split(':=', 1)[1] for a in args if a.startswith('__node:=')]
    node = renamed[-1] if renamed else node
    for k, a in enumerate(args):
        if a == '-p' and k + 1 < len(args) and node in NODE_PARAMETERS:
            name = args[k + 1].split(':=', 1)[0]
            if name not in node_parameter_names(node):
                problems.append(f'-p {name}: node {node!r} declares no parameter {name!r}')
        if a == '--params-file' and k + 1 < len(args):
            target = args[k + 1]
            if not any(c in target for c in '$«') and not (ROOT / target).exists() \
                    and not Path(target).is_absolute():
                problems.append(f'--params-file {target}: no such file')


def _check_ros2(words: list[str], problems: list[str], parse: list) -> None:
    verb = words[1] if len(words) > 1 else ''
    if verb not in ROS2_VERBS:
        problems.append(f'ros2 has no verb {verb!r}')
        return
    args = words[2:]
    if verb == 'run':
        if len(args) < 2:
            return
        pkg, exe = args[0], args[1]
        if not (INSTALL / pkg).is_dir():
            problems.append(f'ros2 run: package {pkg!r} is not in the workspace')
        elif not PLACEHOLDER.search(exe) and not (INSTALL / pkg / 'lib' / pkg / exe).is_file():
            problems.append(f'ros2 run {pkg} {exe}: no executable install/{pkg}/lib/{pkg}/{exe}')
        elif not PLACEHOLDER.search(exe):
            _check_workspace_exe(exe, args[2:], problems, parse)
    elif verb == 'launch':
        if len(args) < 2 or args[0].startswith('-'):
            return
        pkg, name = args[0], args[1]
        launch = INSTALL / pkg / 'share' / pkg / 'launch' / name
        if not launch.is_file():
            problems.append(f'ros2 launch {pkg} {name}: not installed at {launch}')
            return
        declared = launch_arguments(launch)
        for a in args[2:]:
            if ':=' in a and declared is not None and a.split(':=')[0] not in declared:
                problems.append(f'ros2 launch {name}: no launch argument {a.split(":=")[0]!r} '
                                f'(it has {sorted(declared)})')
    elif verb == 'param':
        sub = args[0] if args else ''
        if sub not in PARAM_VERBS:
            problems.append(f'ros2 param has no verb {sub!r}')
        elif len(args) > 1:
            node = args[1].lstrip('/')
            if node not in NODE_NAMES.values():
                problems.append(f'ros2 param {sub}: no node /{node} in the graph')
            elif sub in ('set', 'get', 'describe', 'delete') and len(args) > 2 \
                    and node in NODE_PARAMETERS and args[2] not in node_parameter_names(node):
                problems.append(f'ros2 param {sub} /{node} {args[2]}: no such parameter')
    elif verb == 'service' and args[:1] == ['call'] and len(args) > 2:
        name, kind = args[1], args[2]
        pkg, _, msg = kind.partition('/srv/')
        try:
            getattr(importlib.import_module(f'{pkg}.srv'), msg)
        except (ImportError, AttributeError):
            problems.append(f'ros2 service call {name}: no service type {kind}')
        node, _, srv = name.lstrip('/').partition('/')
        if node not in NODE_NAMES.values() or not _in_sources(f"'~/{srv}'"):
            problems.append(f'ros2 service call: no service {name} in the graph')
    elif verb == 'topic' and len(args) > 1 and args[0] in ('echo', 'pub', 'info', 'hz', 'bw'):
        if args[1] not in TOPICS and args[1] not in ('/rosout', '/parameter_events'):
            problems.append(f'ros2 topic {args[0]}: no topic {args[1]} in the graph')
    elif verb == 'bag' and args and args[0] not in BAG_VERBS:
        problems.append(f'ros2 bag has no verb {args[:1]}')
    elif verb == 'pkg' and args[:1] == ['prefix'] and len(args) > 1 \
            and not (INSTALL / args[1]).is_dir():
        problems.append(f'ros2 pkg prefix {args[1]}: not a package of the workspace')


def _in_sources(text: str) -> bool:
    return any(text in p.read_text(encoding='utf-8')
               for p in (WS / 'src').glob('*/*/*.py'))


def _check_docker(cmd: Command, words: list[str], problems: list[str], parse: list) -> None:
    args = words[1:]
    base = cmd.cwd or ROOT
    if args[:1] == ['build']:
        dockerfile = _option_value(args, '-f') or 'Dockerfile'
        path = base / dockerfile
        if not path.is_file():
            problems.append(f'docker build: no {dockerfile}')
            return
        target = _option_value(args, '--target')
        stages = set(re.findall(r'^FROM\s+\S+\s+AS\s+(\S+)', path.read_text(encoding='utf-8'),
                                re.IGNORECASE | re.MULTILINE))
        if target is not None and target not in stages:
            problems.append(f'docker build: {dockerfile} has no stage {target!r} ({stages})')
    elif args[:1] == ['compose']:
        compose = _option_value(args, '-f')
        if compose is None:
            return
        path = base / compose
        if not path.is_file():
            problems.append(f'docker compose: no {compose}')
            return
        services = set(yaml.safe_load(path.read_text(encoding='utf-8')).get('services', {}))
        rest = args[args.index(compose) + 1:]
        for option in ('--exit-code-from',):
            value = _option_value(rest, option)
            if value is not None and value not in services:
                problems.append(f'docker compose {option} {value}: no such service')
        if rest[:1] and rest[0] in ('run', 'exec'):
            names = [w for w in rest[1:] if not w.startswith('-')]
            if names and names[0] not in services:
                problems.append(f'docker compose {rest[0]}: no service {names[0]!r} in '
                                f'{compose} ({sorted(services)})')
            elif len(names) > 1 and names[1] == 'ros2':
                _check_ros2(names[1:], problems, [])
    elif args[:1] == ['run']:
        rest = [w for w in args[1:] if not w.startswith('-')]
        if len(rest) > 1 and rest[1] == 'ros2':
            _check_ros2(rest[1:], problems, [])


def _check_python(cmd: Command, words: list[str], problems: list[str], parse: list) -> None:
    args = words[1:]
    if args[:1] == ['-m'] and len(args) > 1:
        module = args[1]
        if not _is_module(module):
            problems.append(f'python -m {module}: no such module')
        elif module.startswith('cg_') and not _has_placeholder(args[2:]):
            parse.append(('module', module, args[2:]))
    elif args[:1] == ['-']:
        pass  # the heredoc is checked as a python block
    elif args and not args[0].startswith('-'):
        script = (cmd.cwd or ROOT) / args[0]
        if PLACEHOLDER.search(args[0]):
            return
        if cmd.cwd is not None and not script.is_file():
            problems.append(f'python {args[0]}: no such script')
        elif cmd.cwd is not None and 'ArgumentParser' in script.read_text(encoding='utf-8') \
                and not _has_placeholder(args[1:]):
            parse.append(('script', str(script), args[1:]))


def _is_module(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def check_python_block(block: PythonBlock) -> list[str]:
    """Compile a python snippet and resolve its imports (modules and the names taken)."""
    try:
        tree = ast.parse(textwrap.dedent(block.source))
    except SyntaxError as err:
        return [f'does not compile: {err}']
    problems = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if not _is_module(alias.name):
                    problems.append(f'import {alias.name}: no such module')
        elif isinstance(node, ast.ImportFrom) and node.module:
            try:
                module = importlib.import_module(node.module)
            except ImportError as err:
                problems.append(f'from {node.module} import ...: {err}')
                continue
            for alias in node.names:
                if not hasattr(module, alias.name) and not _is_module(
                        f'{node.module}.{alias.name}'):
                    problems.append(f'from {node.module} import {alias.name}: no such name')
    return problems


# --- parse-check: the real program, stopped right after its argparse --------------------------

PARSE_HARNESS = r"""
import argparse, contextlib, io, json, os, runpy, sys
class Parsed(BaseException):
    pass
depth = [0]
def wrap(original):
    def inner(self, *args, **kwargs):
        depth[0] += 1
        try:
            result = original(self, *args, **kwargs)
        finally:
            depth[0] -= 1
        if depth[0] == 0:
            raise Parsed()
        return result
    return inner
argparse.ArgumentParser.parse_args = wrap(argparse.ArgumentParser.parse_args)
argparse.ArgumentParser.parse_known_args = wrap(argparse.ArgumentParser.parse_known_args)
results = []
for kind, target, args in json.load(sys.stdin):
    err = io.StringIO()
    sys.argv = [os.path.basename(target)] + list(args)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            if kind == 'module':
                runpy.run_module(target, run_name='__main__', alter_sys=True)
            else:
                sys.path.insert(0, os.path.dirname(target))
                runpy.run_path(target, run_name='__main__')
        results.append('the program ended without parsing arguments')
    except Parsed:
        results.append(None)
    except SystemExit as exc:
        results.append(f'exit {exc.code}: {err.getvalue().strip()}')
    except Exception as exc:
        results.append(f'{type(exc).__name__}: {exc}')
print(json.dumps(results))
"""


def parse_check(items: list[tuple[str, str, list[str]]], cwd: Path) -> list[str | None]:
    """Parse-check ``items`` in one subprocess; None per item that parsed, else the problem."""
    if not items:
        return []
    env = dict(os.environ, PATH=run_sh_path())
    done = subprocess.run([sys.executable, '-c', PARSE_HARNESS], input=json.dumps(items),
                          capture_output=True, text=True, cwd=cwd, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


# --- the tests ---------------------------------------------------------------------------------

COMMANDS, BLOCKS = all_commands()


def _resolve_all(commands: list[Command]) -> tuple[dict[str, list[str]], list]:
    problems: dict[str, list[str]] = {}
    parse: list[tuple[str, tuple]] = []
    for cmd in commands:
        found = problems.setdefault(cmd.where, [])
        mine: list = []
        check(cmd, found, mine)
        if not cmd.inline:
            parse += [(cmd.where, item) for item in mine]
    return problems, parse


def _problems(commands: list[Command], cwd: Path) -> dict[str, list[str]]:
    """Resolve and parse-check ``commands``: where -> problems (only those with some)."""
    problems, parse = _resolve_all(commands)
    for (where, _), result in zip(parse, parse_check([item for _, item in parse], cwd)):
        if result is not None:
            problems[where].append(f'arguments refused: {result}')
    return {where: p for where, p in problems.items() if p}


def test_the_docs_hold_commands():
    assert len(COMMANDS) > 50 and any(c.doc == 'README.md' for c in COMMANDS)


BOGUS = """\
A table cell: `./run.sh exec paper_repo`, and `./run.sh deploy`.

```bash
ros2 run cg_mrac mrac_nod --ros-args
ros2 run cg_mrac mrac_node --ros-args -p gamma_zz:=1.0
supervisor --sceanrio fig3_aft
docker compose -f docker/compose.yml up
docker compose -f docker/compose.yaml run --rm test
ros2 launch cg_bringup cg_mrac.launch.py scenarios:=fig3_aft
ros2 param set /mrac gamma 2.0
python bench/no_such.py
python -m cg_bringup.no_such
patch -p1 < /elsewhere/cg_mrac_copy/bench/run_all.py
```

```python
from cg_sim.simulator import simulate_everything
```
"""


def test_the_checker_catches_what_does_not_exist(tmp_path):
    doc = tmp_path / 'bogus.md'
    doc.write_text(BOGUS, encoding='utf-8')
    commands, blocks = extract(doc)
    found = _problems(commands, tmp_path)
    assert sorted(int(w.split(':')[1]) for w in found) == [1, 1, *range(4, 14)], found
    assert check_python_block(blocks[0]) == [
        'from cg_sim.simulator import simulate_everything: no such name']


@pytest.mark.parametrize('doc', [str(p.relative_to(ROOT)) for p in DOCS])
def test_every_command_resolves_and_parses(doc, tmp_path):
    bad = _problems([c for c in COMMANDS if c.doc == doc], tmp_path)
    assert not bad, '\n'.join(f'{w}\n    ' + '\n    '.join(p) for w, p in bad.items())


@pytest.mark.parametrize('block', BLOCKS, ids=[f'{b.doc}:{b.line}' for b in BLOCKS])
def test_python_snippets_compile_and_import(block):
    assert not check_python_block(block), (block.doc, block.line, check_python_block(block))


def _tools() -> list[str]:
    nodes = node_executables()
    named = set()
    for cmd in COMMANDS:
        for w in cmd.words[:3]:
            if w in _workspace_executables() and w not in nodes:
                named.add(w)
    return sorted(named)


@pytest.mark.parametrize('tool', _tools())
def test_every_tool_the_docs_name_runs_from_run_sh(tool, tmp_path):
    done = subprocess.run([str(RUN_SH), 'exec', tool, '--help'], capture_output=True,
                          text=True, cwd=tmp_path, timeout=120)
    assert done.returncode == 0, done.stderr
    assert 'usage:' in done.stdout.lower(), done.stdout


def test_run_sh_shell_has_the_executables_on_path(tmp_path):
    names = sorted(_workspace_executables())
    done = subprocess.run([str(RUN_SH), 'shell'], input=f'command -v {" ".join(names)}\n',
                          capture_output=True, text=True, cwd=tmp_path, timeout=120)
    found = [Path(p).name for p in done.stdout.split()]
    assert found == names, (done.stdout, done.stderr)


def _tool_commands(tool: str, needs: str = '') -> list[tuple[str, list[str]]]:
    out = {}
    for cmd in COMMANDS:
        words = cmd.words
        if words[:2] == ['./run.sh', 'exec']:
            words = words[2:]
        if words and Path(words[0]).name == tool and (not needs or needs in words) \
                and not _has_placeholder(words[1:]):
            out.setdefault(' '.join(words), (cmd.where, words[1:]))
    return list(out.values())


def _with(args: list[str], option: str, value: str) -> list[str]:
    args = list(args)
    if option in args:
        args[args.index(option) + 1] = value
    else:
        args += [option, value]
    return args


SUPERVISOR_RUNS = _tool_commands('supervisor')


@pytest.mark.graph
@pytest.mark.parametrize('where, args', SUPERVISOR_RUNS, ids=[w for w, _ in SUPERVISOR_RUNS])
def test_supervisor_commands_run_short(where, args, tmp_path):
    args = _with(_with(args, '--duration-s', '0.3'), '--log-dir', str(tmp_path / 'logs'))
    if '--record' in args:
        args = _with(args, '--record', str(tmp_path / 'bag'))
    done = subprocess.run([str(RUN_SH), 'exec', 'supervisor', *args], capture_output=True,
                          text=True, cwd=tmp_path, timeout=300)
    assert done.returncode == 0, (where, done.stderr[-3000:])
    if '--record' in args:
        assert (tmp_path / 'bag' / 'metadata.yaml').is_file(), where


def _bags(args: list[str]) -> list[str]:
    """Return the positional (bag) arguments of an ``analyse`` command line."""
    valued = ('--sim', '--out', '--label', '--dt-s', '--duration-s')
    return [a for i, a in enumerate(args)
            if not a.startswith('-') and (i == 0 or args[i - 1] not in valued)]


#: ``analyse --sim`` without bags: an in-process simulation, run here with --duration-s 2.
ANALYSE_SIMS = [(w, a) for w, a in _tool_commands('analyse', '--sim') if not _bags(a)]


@pytest.mark.parametrize('where, args', ANALYSE_SIMS, ids=[w for w, _ in ANALYSE_SIMS])
def test_analyse_sim_commands_run_short(where, args, tmp_path):
    args = _with(args, '--duration-s', '2')
    done = subprocess.run([str(RUN_SH), 'exec', 'analyse', *args], capture_output=True,
                          text=True, cwd=tmp_path, timeout=300)
    assert done.returncode == 0, (where, done.stderr[-3000:])
    out = tmp_path / _option_value(args, '--out')
    assert (out / 'metrics.md').is_file(), where

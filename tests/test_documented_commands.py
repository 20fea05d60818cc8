"""Every command shown in README.md, docs/*.md and msg_docs/*.md runs here, with its flags.

The commands are *parsed* from the documents, never copied into this file:

- every ```sh block: lines ending in ``\\`` are joined, ``# comments`` dropped; an alternative
  spelled out in a comment (``# or, in the venv: .venv/bin/predictor --ros-args ...``) is a
  command too, its ``...`` standing for the rest of the line above;
- the first column of the README's "Command-line tools" table (a cell's ``--rate R`` fragment
  continues the command before it: ``fst-replay BAG --rate R``);
- backticked commands in prose that start with a known executable (a console script of
  setup.py, ``.venv/bin/<script>``, ``ros2 run``, ``make``, ``colcon``) or are arguments of the
  node (``--ros-args ...``, ``--params-file``, ``-r from:=to``). Parameter assignments alone
  (``use_sim_time:=true``) are not commands; they are tested with the node in tests/ros/.
  ``ros2 topic``/``ros2 bag`` are ros2cli's commands (not installable here), not this package's.

The README's ROS 2 quick start shows them in ```sh blocks (``ros2 launch``, ``ros2 bag play
--clock``, ``ros2 topic echo``): those lines are :class:`NotRun`, each checked by the test
that runs its faithful equivalent here (``fst-replay BAG --rate R`` plays the same installed
bag with ``/clock``; the test's subscription is what ``ros2 topic echo`` prints; the launch
file's arguments are those of the installed XML).

``REGISTRY`` maps every parsed command (whitespace-normalised) to the tests of this module
that run it (:class:`Run`), or says why it is not run here: the same command line as another
entry (:class:`Same`), a mention of a tool rather than a command line (:class:`Mention`),
covered by another test file (:class:`Elsewhere`, whose reference is checked) or impossible
inside the suite (:class:`NotRun`). ``test_every_documented_command_has_an_entry`` fails for
a newly documented command without one, ``test_every_entry_is_still_documented`` for an entry
whose command left the documents.

How commands run: each test takes the documented words from the parser (:func:`doc`) and only
substitutes placeholders (DIR, OUT, BAG, FILE, R) by temporary paths. Commands naming the
repository's files (``bags/...``, ``out/hs``) run in a temporary directory holding a copy of
``bags/``, so nothing is written into the checkout; those naming the installed share
directory (``install/fst_ros/share/fst_ros/...``) run at the root of a workspace whose
``install/fst_ros`` prefix holds what setup.py installs there; caches and ROS logs go to the session's
scratch directory (tests/conftest.py). ``.venv/bin/X`` and ``X`` are the console scripts next
to ``sys.executable``; ``ros2 run fst_ros X`` is resolved by tests/ros2run.py (ros2cli's own
search) in an ament prefix whose ``lib/fst_ros`` holds those console scripts, as an install
would; that colcon itself builds and installs them is tests/test_layout.py's job (not rebuilt
here). Live commands run in an isolated ROS domain until they have shown that they work, then
get SIGINT and must exit 0.

Bad input: every documented executable gets at least one bad argument, which must give exit
code 2 and one line naming the problem (no traceback).
"""
from __future__ import annotations

import functools
import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

import userdocs
from ros2run import find_executable

REPO = Path(__file__).resolve().parents[1]
TESTS = REPO / 'tests'
DOCS = [*userdocs.files(), *sorted((REPO / 'msg_docs').glob('*.md'))]   # tests/userdocs.py
VENV_BIN = Path(sys.executable).parent
SCRATCH = Path(os.environ['FST_ROS_TEST_SCRATCH'])          # tests/conftest.py


# -- parsing the documents --------------------------------------------------------------------

def console_scripts():
    """Names of the console scripts declared in setup.py."""
    return re.findall(r"'([\w-]+) = [\w.]+:\w+'", (REPO / 'setup.py').read_text())


SCRIPTS = console_scripts()
_EXE = '|'.join(re.escape(s) for s in sorted(SCRIPTS, key=len, reverse=True))
COMMAND_START = re.compile(rf'^(?:(?:\.venv/bin/)?(?:{_EXE})|ros2 run|make|colcon)(?=\s|$)')
NODE_ARGUMENTS = re.compile(r'^(?:--ros-args|--params-file)(?=\s|$)|^-[rp] \S+:=\S*$')
FENCE = re.compile(r'^\s*```(\S*)\s*$')


@dataclass
class Doc:
    """One documented command: its normalised text, the words to run, where it is shown."""

    text: str
    argv: list
    where: list = field(default_factory=list)


def normalise(text):
    """The registry key of a command: whitespace collapsed."""
    return ' '.join(text.split())


def _fenced(lines):
    """{line index: language of the fenced block it belongs to (fence lines included)}."""
    inside, lang = {}, None
    for i, line in enumerate(lines):
        m = FENCE.match(line)
        if m and lang is None:
            lang = m.group(1) or 'text'
            inside[i] = lang
        elif m:
            inside[i] = lang
            lang = None
        elif lang is not None:
            inside[i] = lang
    return inside


def _sh_commands(lines, fenced):
    """(line number, text, argv) of the commands of the ```sh blocks."""
    out, buf, start, previous = [], '', None, None
    for i, line in enumerate(lines):
        if fenced.get(i) != 'sh' or FENCE.match(line):
            previous = None if FENCE.match(line) else previous
            continue
        if start is None:
            start = i + 1
        if line.rstrip().endswith('\\'):
            buf += line.rstrip()[:-1] + ' '
            continue
        logical, buf = buf + line, ''
        words = shlex.split(logical, comments=True)
        if words:
            out.append((start, ' '.join(words), words))
            previous = words
        comment = re.search(r'(?:^|\s)#(.*)$', logical)
        alternative = comment and re.search(r':\s*(\S.*)$', comment.group(1))
        if alternative and COMMAND_START.match(alternative.group(1).strip()):
            text = alternative.group(1).strip()
            alt = text.split()
            if alt[-1] == '...' and previous and alt[-2] in previous:
                alt = alt[:-1] + previous[previous.index(alt[-2]) + 1:]
            out.append((start, text, alt))
        start = None
    return out


def _tools_table(lines):
    """(line number, cell) of the first column of the README's command-line tools table."""
    head = next(i for i, line in enumerate(lines) if 'Command-line tools' in line)
    rows = []
    for i in range(head + 1, len(lines)):
        if lines[i].startswith('|'):
            rows.append((i + 1, lines[i].split('|')[1]))
        elif rows:
            break
    assert len(rows) > 2 and set(rows[1][1].strip()) <= set('-: '), 'tools table not found'
    return rows[2:]


def _table_commands(lines):
    out = []
    for number, cell in _tools_table(lines):
        previous = None
        for span in re.findall(r'`([^`]+)`', cell):
            words = span.split()
            if words[0].startswith('-') and previous:      # `--rate R`: continues the command
                head = [w for w in previous[:next((k for k, w in enumerate(previous)
                                                   if w.startswith('-')), len(previous))]]
                words = head + words
            out.append((number, ' '.join(words), words))
            previous = words
    return out


def _prose_commands(text, skip_lines):
    """(line number, text, argv) of backticked commands outside fenced blocks and tables."""
    lines = text.splitlines()
    fenced = _fenced(lines)
    kept = '\n'.join('' if (i in fenced or i + 1 in skip_lines) else line
                     for i, line in enumerate(lines))
    out = []
    for m in re.finditer(r'`([^`]+)`', kept):
        span = normalise(m.group(1))
        if COMMAND_START.match(span) or NODE_ARGUMENTS.match(span):
            out.append((kept.count('\n', 0, m.start()) + 1, span, span.split()))
    return out


@functools.lru_cache(maxsize=None)
def documented():
    """{normalised command: Doc} over README.md, docs/*.md and msg_docs/*.md."""
    found = {}
    for path in DOCS:
        text = path.read_text()
        lines = text.splitlines()
        name = path.relative_to(REPO).as_posix()
        table, table_lines = [], set()
        if path.name == 'README.md' and path.parent == REPO:
            table = _table_commands(lines)
            table_lines = {n for n, _ in _tools_table(lines)}
        for kind, entries in (('sh block', _sh_commands(lines, _fenced(lines))),
                              ('tools table', table),
                              ('prose', _prose_commands(text, table_lines))):
            for number, command, argv in entries:
                key = normalise(command)
                found.setdefault(key, Doc(key, argv)).where.append(f'{name}:{number} ({kind})')
    return found


def doc(key):
    """The documented command ``key`` (fails when it is no longer documented)."""
    commands = documented()
    assert key in commands, f'{key!r} is no longer documented'
    return commands[key]


def substitute(words, **placeholders):
    """The words with each placeholder word (DIR, OUT, BAG, ...) replaced."""
    return [str(placeholders.get(w, w)) for w in words]


def all_options(words):
    """``fst-precompute [--out FILE] [--max-kmh 120]`` -> every optional flag given."""
    return [w.strip('[]') for w in words]


# -- the registry ------------------------------------------------------------------------------

@dataclass(frozen=True)
class Run:
    """Run by these tests of this module."""

    tests: tuple
    why: str = ''


@dataclass(frozen=True)
class Same:
    """The same command line as the entry ``key`` (its runner covers this one)."""

    key: str
    why: str


@dataclass(frozen=True)
class Mention:
    """Names a tool in a sentence; its command lines are entries of their own."""

    why: str


@dataclass(frozen=True)
class Elsewhere:
    """Covered by another test (``tests/file.py::name``, checked to exist)."""

    ref: str
    why: str


@dataclass(frozen=True)
class NotRun:
    """Cannot run inside the test suite; ``check`` (a test here) checks what can be."""

    check: str
    why: str


LIVE_NODE = ('ros2 run fst_ros predictor --ros-args -p '
             'layout_file:=bags/tracks/underground_run.yaml')
RATE_REPLAY = 'fst-replay bags/underground_run --rate 2'
HS_REPLAY = ('fst-replay bags/high_speed_run --out out/hs --layout '
             'bags/tracks/high_speed_run.yaml -p table_max_speed_kmh:=320')
PRECOMPUTE_TABLE = 'fst-precompute [--out FILE] [--max-kmh 120] [--S auto] [--tol 1e-4]'
MAKE_BAGS = 'fst-make-bags --out bags'
DMF_TRAIN = 'fst-dmf --train [FILE] --out DIR [--periods-at 40,80,120]'
SWEEP = ('fst-sweep --grid L=5,6 --grid k2=25e6,50e6 --speed 60 --lambda-min 0.4 --lambda-max 2 '
         '--band 20 --out DIR')
SHARE = 'install/fst_ros/share/fst_ros'
#: the README's ROS 2 quick start
PARAMS_NODE = f'ros2 run fst_ros predictor --ros-args --params-file {SHARE}/config/predictor.yaml'
LAUNCH = 'ros2 launch fst_ros predictor.launch.xml namespace:=train1'
SIM_NODE = (f'ros2 run fst_ros predictor --ros-args -p use_sim_time:=true -p '
            f'layout_file:={SHARE}/bags/tracks/underground_run.yaml')
BAG_PLAY = f'ros2 bag play --clock {SHARE}/bags/underground_run'
TOPIC_ECHO = 'ros2 topic echo /contact_force'
#: docs/launch.md's launch lines (besides the README's LAUNCH)
LAUNCH_LINES = ('ros2 launch fst_ros predictor.launch.xml',
                'ros2 launch fst_ros predictor.launch.xml namespace:=train1 use_sim_time:=true',
                'ros2 launch fst_ros predictor.launch.xml params_file:=/path/to/my_predictor.yaml '
                'record_bag:=run1',
                'ros2 launch fst_ros predictor.launch.xml use_sim_time:=true')
PRECOMPUTE_TRAIN = ('fst-precompute --train [FILE] [--out FILE] [--max-kmh 120] [--S auto] '
                    '[--tol 1e-4]')

REGISTRY = {
    # README, set-up
    'make demo': Run(('test_make_demo',), 'make -n demo: the target resolves to `python -m '
                     'fst_ros.cli.demo` in this venv; the job itself is tests/test_demo.py '
                     '(in process) and `ros2 run fst_ros fst-demo` below, not run a third time'),
    'make test': NotRun('test_make_test', 'make test runs this very suite (recursion); '
                        'tests/test_readme.py::test_ci_calls_the_readme_test_command checks '
                        'that .ci/run runs it'),
    # README, ROS 2 quick start
    PARAMS_NODE: Run(('test_ros2_run_with_the_installed_params_file',)),
    **{line: NotRun('test_ros2_launch_line_names_the_installed_launch_file',
                    'ros2 launch (the launch package) is not installable here; the check: the '
                    'launch file is installed and declares every argument the line gives')
       for line in (LAUNCH, *LAUNCH_LINES)},
    SIM_NODE: Run(('test_live_node_fed_by_the_rate_replay',)),
    BAG_PLAY: NotRun('test_live_node_fed_by_the_rate_replay',
                     'ros2 bag (rosbag2) is not installable here; its faithful equivalent, '
                     '`fst-replay BAG --rate 2` of the same installed bag with /clock from its '
                     'log times, feeds the sim-time node there'),
    TOPIC_ECHO: NotRun('test_live_node_fed_by_the_rate_replay',
                       'ros2 topic (ros2cli) is not installable here; the test subscribes to '
                       '/contact_force (reliable, as the node offers) and checks what arrives'),
    # docs/node.md, the node
    LIVE_NODE: Run(('test_node_interrupted_while_building_its_table_exits_0',)),
    '.venv/bin/predictor --ros-args ...': Run(('test_venv_predictor',)),
    # docs/bags.md, bags and replay
    HS_REPLAY: Run(('test_offline_replay_of_the_high_speed_run',
                    'test_node_with_table_max_speed_320_comes_up'), 'slow: builds 0-320 km/h'),
    RATE_REPLAY: Run(('test_rate_replay_exits_0_on_sigint',)),
    # docs/dependencies.md: what a rosdep user installs (outside this venv: not run here)
    **{line: NotRun('test_dependency_install_lines_pin_the_lock', why) for line, why in (
        ('rosdep install --from-paths src --ignore-src -y',
         'rosdep is not installable here; tests/test_dependencies.py checks that every import '
         'is a package.xml dependency by its rosdep key, or a stated exception'),
        ('python3 -m pip install --user --break-system-packages mcap==1.6.0 '
         'threadpoolctl==3.8.0', 'installs into the user site (outside the test scratch)'),
        ('python3 -m venv --system-site-packages ~/fst_venv', 'writes to the home directory'),
        ('~/fst_venv/bin/python -m pip install mcap==1.6.0 threadpoolctl==3.8.0',
         'installs into ~/fst_venv'),
        ('. ~/fst_venv/bin/activate', 'activates ~/fst_venv'),
        ('python3 -m pip install --user --break-system-packages rosbags==0.11.9 '
         'mcap-ros2-support==0.6.0 pytest-xdist==3.8.0',
         'installs into the user site (outside the test scratch)'))},
    'python -m colcon build --packages-select fst_ros': Elsewhere(
        'tests/test_layout.py::colcon_install',
        'test_layout.py builds the package with the venv\'s colcon (the interpreter of the '
        'venv, as the line has it); not rebuilt here'),
    'make test-noble': Elsewhere(
        'tests/test_suite_layout.py::test_the_noble_smoke_set_is_explicit',
        'the third phase of make test (scripts/run_tests.sh) is make test-noble; running it '
        'here would recurse; that test checks the set it runs'),
    # README, quick start and command-line tools
    'colcon build --packages-select fst_ros && . install/setup.sh': Elsewhere(
        'tests/test_layout.py::colcon_install',
        'test_layout.py builds the package with colcon (`--base-paths src`, not '
        '`--packages-select`) and sources install/setup.sh (_sourced_env); not rebuilt here'),
    'ros2 run fst_ros predictor --help': Run(('test_ros2_run_predictor_help',)),
    'ros2 run fst_ros fst-demo': Run(('test_ros2_run_fst_demo',)),
    # README, command-line tools table
    'fst-track-figures --out DIR': Run(('test_track_figures',)),
    'fst-dmf --out DIR': Run(('test_dmf',), 'slow: 0-300 km/h, two damping ratios'),
    PRECOMPUTE_TABLE: Run(('test_precompute_with_every_documented_flag',), 'slow: a 0-120 '
                          'km/h table'),
    DMF_TRAIN: Run(('test_dmf_train',), 'slow: loads the 0-120 km/h train table that '
                   'test_precompute_train_with_every_documented_flag put in the cache'),
    PRECOMPUTE_TRAIN: Run(('test_precompute_train_with_every_documented_flag',),
                          'slow: a 0-120 km/h train table, --out FILE its cache path'),
    'fst-timedomain --speed 80 --out DIR': Run(('test_timedomain',)),
    'fst-roughness --spectrum iso3095 --speed 80 --out DIR': Elsewhere(
        'tests/cli/test_roughness_cli.py::test_documented_default_run', 'slow: 34 s, full band'),
    'fst-roughness --spectrum cnossos-average --length 12 --lambda-min 0.5 --train --speed 60 '
    '--speed 120 --out DIR': Elsewhere('tests/cli/test_roughness_cli.py::test_documented_car_run',
                                       'the car at a reduced band'),
    'fst-roughness --profile FILE --speed 80 --out DIR': Elsewhere(
        'tests/cli/test_roughness_cli.py::test_documented_profile_run', 'a written profile CSV'),
    ('fst-roughness --profile FILE --speed-profile SPEEDS --table-speeds 20,30,40,50,60,70 '
     '--table-lambda-min 0.5 --table-f-max 40 --smooth-step-kmh 5 --out DIR'): Elsewhere(
        'tests/cli/test_roughness_speed_profile.py::test_documented_braking_run',
        'a braking profile over a written profile CSV, small tables'),
    ('fst-roughness --profile FILE --speed-profile SPEEDS --train --table-speeds '
     '20,30,40,50,60,70 --table-lambda-min 0.5 --table-f-max 40 --smooth-step-kmh 5 --out DIR'):
        Elsewhere('tests/cli/test_roughness_speed_profile.py::test_documented_train_run',
                  'slow: the car'),
    ('fst-roughness --profile FILE --speed 40 --lambda-min 0.5 --f-max 40 --out DIR'):
        Elsewhere('tests/cli/test_roughness_speed_profile.py::'
                  'test_constant_speed_profile_reproduces_the_speed_run',
                  'the constant-speed check against the speed profile'),
    'fst-invert --out DIR': Elsewhere(
        'tests/cli/test_invert_cli.py::test_documented_default_run',
        'slow: 55 s, three speeds, three tracks, the slab histories; pins the README table'),
    ('fst-invert --train --speed 60 --n-mu 2 --lambda-min 0.4 --lambda-max 2 --f-max 100 '
     '--no-slab-history --out DIR'): Elsewhere('tests/cli/test_invert_cli.py::test_documented_car_run',
                             'the car at a reduced resolution'),
    SWEEP: Elsewhere('tests/cli/test_sweep_cli.py::test_documented_run',
                     'a 2 x 2 grid at 60 km/h (about 6 s on one core); pins the README table'),
    'fst-sweep': Mention('`fst-sweep` in a sentence; its command line is an entry'),
    'fst-dmf': Mention('`fst-dmf` in a sentence (the scale-out options); its command lines '
                       'are entries'),
    ('fst-precompute --roughness --table-speeds 20,40,60 --n-mu 4 --lambda-min 0.5 --f-max 60 '
     '--cluster local --workers 2 --out FILE'): Elsewhere(
        'tests/compute/test_compute_cli.py::test_documented_roughness_table_on_a_local_cluster',
        'starts a 2-worker Dask LocalCluster; the table equals the serial build bit for bit'),
    ('fst-sweep --grid L=5,6 --grid k2=25e6,50e6 --speed 60 --lambda-min 0.4 --lambda-max 2 '
     '--scheduler tcp://HOST:8786 --out DIR'): Elsewhere(
        'tests/compute/test_compute_cli.py::test_documented_sweep_on_a_scheduler',
        'HOST:8786 is the scheduler of a LocalCluster the test starts'),
    'fst-timedomain': Mention('`fst-timedomain` in a sentence (its slab_forces.csv); its '
                              'command line is an entry'),
    'fst-invert': Mention('`fst-invert` in a sentence (the README\'s section title is the '
                          'tool\'s name); its command lines are entries'),
    'fst-roughness': Mention('`fst-roughness` in a sentence; its command lines are entries'),
    'fst-bag info BAG': Run(('test_bag_info',)),
    'fst-bag recover BAG': Run(('test_bag_recover_truncated_bag',)),
    'fst-replay BAG --out OUT': Run(('test_offline_replay',)),
    'fst-replay BAG --rate R': Same(RATE_REPLAY, 'the code block fills in BAG and R'),
    MAKE_BAGS: Run(('test_make_bags',), 'byte for byte as '
                   'tests/sim/test_bag_generator.py::test_bags_are_reproducible_byte_for_byte '
                   'does through `python -m`; here the console script, relative --out, < 1 s'),
    # README and docs/, prose
    'ros2 run': Mention('`ros2 run` in a sentence; every `ros2 run fst_ros ...` line is run'),
    'make': Mention('`make` in a sentence; `make demo` / `make test` are entries'),
    'ros2 run fst_ros <tool>': Elsewhere(
        'tests/test_layout.py::test_ros2_run_finds_and_runs_every_executable',
        'every console script resolved by ros2run.py from the colcon install and run with '
        '--help'),
    'fst-precompute': Run(('test_precompute_into_the_cache',), 'slow when the cache is cold'),
    'fst-bag recover DIR': Run(('test_bag_recover_after_sigkill_of_a_recording_node',)),
    'fst-replay': Mention('`fst-replay` in a sentence; its command lines are entries'),
    'fst-dmf --train': Same(DMF_TRAIN, 'the command named in a sentence'),
    'fst-make-bags': Run(('test_make_bags',), 'the default --out is bags'),
    # msg_docs
    'ros2 run fst_ros predictor': Run(('test_bare_node_name_and_topics',)),
    '--ros-args -r __ns:=/train1': Run(('test_node_namespace_and_remapping',)),
    '-r speed:=/tacho/speed': Run(('test_node_namespace_and_remapping',)),
    '-r speed:=...': Same('-r speed:=/tacho/speed', 'the same remapping, target elided'),
    'fst-replay --rate': Same(RATE_REPLAY, 'the flag named in a sentence'),
    '--ros-args -p name:=value': Same(LIVE_NODE, 'the -p syntax, used by every node run here'),
    '--params-file': Same(PARAMS_NODE, 'the flag named in msg_docs/parameters.md; the README '
                          'runs it with the installed config/predictor.yaml'),
    'fst-precompute --out FILE': Run(('test_precompute_out_file_is_used_by_the_node',)),
    (LIVE_NODE + ' -p invert.build:=lazy'): Elsewhere(
        'tests/ros/test_invert_node.py::test_lazy_node_computes_the_speeds_it_needs',
        'the node with invert.build lazy on the small table and an empty cache there; this '
        'line without the parameter is LIVE_NODE, run here (its invert table built at '
        'start-up)'),
}


def test_the_documents_yield_commands_of_every_kind():
    kinds = {w.rsplit('(', 1)[-1] for d in documented().values() for w in d.where}
    assert kinds == {'sh block)', 'tools table)', 'prose)'}
    # a comment's alternative is expanded from the line above it
    venv = doc('.venv/bin/predictor --ros-args ...').argv
    assert venv[0] == '.venv/bin/predictor' and venv[1:] == doc(LIVE_NODE).argv[4:]
    # a table cell's `--rate R` continues the command before it
    assert doc('fst-replay BAG --rate R').argv == ['fst-replay', 'BAG', '--rate', 'R']
    # continuation lines are joined, comments dropped
    assert doc(HS_REPLAY).argv[-2:] == ['-p', 'table_max_speed_kmh:=320']


def test_every_documented_command_has_an_entry():
    missing = {k: d.where for k, d in documented().items() if k not in REGISTRY}
    assert not missing, f'documented commands without a runner in REGISTRY: {missing}'


def test_every_entry_is_still_documented():
    stale = sorted(set(REGISTRY) - set(documented()))
    assert not stale, f'REGISTRY entries no longer documented: {stale}'


def test_every_entry_points_at_something_real():
    for key, entry in REGISTRY.items():
        if isinstance(entry, Run):
            for name in entry.tests:
                assert callable(globals().get(name)) and name.startswith('test_'), (key, name)
        elif isinstance(entry, NotRun):
            assert callable(globals().get(entry.check)), (key, entry.check)
        elif isinstance(entry, Same):
            assert isinstance(REGISTRY.get(entry.key), Run), (key, entry.key)
        elif isinstance(entry, Elsewhere):
            path, name = entry.ref.split('::')
            assert re.search(rf'^def {re.escape(name)}\(', (REPO / path).read_text(), re.M), \
                entry.ref
        else:
            assert isinstance(entry, Mention) and entry.why, key


def test_every_documented_executable_has_a_bad_input_case():
    exes = set()
    for d in documented().values():
        words = d.argv[3:] if d.argv[:2] == ['ros2', 'run'] else d.argv
        if words and Path(words[0]).name in SCRIPTS:
            exes.add(Path(words[0]).name)
    assert exes - {c[0] for c in BAD_INPUT} == set()
    assert len(exes) >= 8


# -- running commands ---------------------------------------------------------------------------

def _env(**extra):
    """os.environ for a child (the ROS wheels re-bootstrap in it), output unbuffered."""
    env = dict(os.environ, PYTHONUNBUFFERED='1', **extra)
    env.pop('_ROS_WHEELS_BOOTSTRAP_COMPLETE', None)
    return env


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    """A colcon workspace root: ``install/fst_ros`` is the package's install prefix."""
    return tmp_path_factory.mktemp('ws')


@pytest.fixture(scope='module')
def ament_prefix(workspace):
    """An install prefix of fst_ros, ``<workspace>/install/fst_ros``: the ament index marker,
    lib/fst_ros/<console scripts> and in share/fst_ros the package.xml, config/*.yaml and
    bags/ (with bags/tracks/) that setup.py installs (tests/test_layout.py checks colcon's)."""
    prefix = workspace / 'install' / 'fst_ros'
    index = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
    index.mkdir(parents=True)
    (index / 'fst_ros').write_text('')
    share = prefix / 'share' / 'fst_ros'
    (share / 'config').mkdir(parents=True)
    shutil.copy2(REPO / 'package.xml', share / 'package.xml')
    for path in (REPO / 'config').glob('*.yaml'):
        shutil.copy2(path, share / 'config' / path.name)
    shutil.copytree(REPO / 'bags', share / 'bags')
    assert doc(PARAMS_NODE).argv[-1].startswith(f'{SHARE}/')
    assert prefix.relative_to(workspace) / 'share' / 'fst_ros' == Path(SHARE)
    lib = prefix / 'lib' / 'fst_ros'
    lib.mkdir(parents=True)
    for script in SCRIPTS:
        shutil.copy2(VENV_BIN / script, lib / script)
    return prefix


def resolve(words, prefix=None):
    """(argv, env) that run the documented words as the user's shell would."""
    env = _env()
    if words[:2] == ['ros2', 'run']:
        assert prefix is not None, 'ros2 run needs the ament_prefix fixture'
        env['AMENT_PREFIX_PATH'] = os.pathsep.join(
            p for p in (str(prefix), os.environ.get('AMENT_PREFIX_PATH', '')) if p)
        package, executable, *rest = words[2:]
        return [str(find_executable(package, executable, env)), *rest], env
    exe = Path(words[0])
    assert exe.name in SCRIPTS and str(exe.parent) in ('.', '.venv/bin'), words
    return [str(VENV_BIN / exe.name), *words[1:]], env


def run(words, cwd, prefix=None, timeout=300, **env):
    """Run a documented command to its end; returns the CompletedProcess."""
    argv, base = resolve(words, prefix)
    base.update(env)
    return subprocess.run(argv, cwd=cwd, env=base, capture_output=True, text=True,
                          timeout=timeout)


class Proc:
    """A started command (own process group) whose merged output a thread collects."""

    def __init__(self, words, cwd, prefix=None, **env):
        argv, base = resolve(words, prefix)
        base.update(env)
        self.popen = subprocess.Popen(argv, cwd=cwd, env=base, stdout=subprocess.PIPE,
                                      stderr=subprocess.STDOUT, text=True,
                                      start_new_session=True)
        self.lines = []
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self):
        for line in self.popen.stdout:
            self.lines.append(line)

    @property
    def output(self):
        return ''.join(self.lines)

    def wait_for(self, pattern, timeout):
        """True once the output matches ``pattern``; False on timeout or exit."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if re.search(pattern, self.output, re.M):
                return True
            if self.popen.poll() is not None:
                self.reader.join(timeout=5)
                return bool(re.search(pattern, self.output, re.M))
            time.sleep(0.1)
        return False

    def signal(self, sig, timeout=30):
        """Send ``sig``; returns the exit code, or None if it still runs after ``timeout``."""
        if self.popen.poll() is None:
            self.popen.send_signal(sig)
        try:
            code = self.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None
        self.reader.join(timeout=5)
        return code

    def kill(self):
        """SIGKILL this process and what it started (its process group), if still there."""
        if self.popen.poll() is None:
            try:
                os.killpg(self.popen.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        self.popen.wait(timeout=30)
        self.reader.join(timeout=5)


@pytest.fixture
def procs():
    """Start :class:`Proc` objects; whatever still runs at teardown is killed."""
    started = []

    def start(*args, **kwargs):
        proc = Proc(*args, **kwargs)
        started.append(proc)
        return proc

    yield start
    for proc in started:
        proc.kill()


class Listener:
    """An rclpy context in the test's ROS domain with one node spinning in a thread."""

    def __init__(self, domain_id):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.rclpy = rclpy
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx, domain_id=domain_id)
        self.node = rclpy.create_node('documented_commands_listener', context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def collect(self, msg_type, topic, best_effort=False):
        """Subscribe; returns the list receiving (wall time, message)."""
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT if best_effort
                         else ReliabilityPolicy.RELIABLE)
        got = []
        self.node.create_subscription(msg_type, topic,
                                      lambda m: got.append((time.monotonic(), m)), qos)
        return got

    def wait_for(self, predicate, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            time.sleep(0.05)
        return bool(predicate())

    def close(self):
        self.executor.shutdown()
        self.thread.join(timeout=5)
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.ctx)


@pytest.fixture
def listener(ros_domain_id):
    lis = Listener(ros_domain_id)
    yield lis
    lis.close()


@pytest.fixture(scope='module')
def workdir(tmp_path_factory):
    """A directory holding a copy of bags/: the documents' relative paths resolve in it."""
    work = tmp_path_factory.mktemp('work')
    shutil.copytree(REPO / 'bags', work / 'bags')
    return work


def _no_traceback(proc_output):
    assert 'Traceback' not in proc_output, proc_output[-3000:]


# -- tables: fst-precompute --------------------------------------------------------------------

@pytest.fixture(scope='module')
def default_table(tmp_path_factory):
    """`fst-precompute` as documented (no flags): the default table, into the cache."""
    proc = run(doc('fst-precompute').argv, cwd=tmp_path_factory.mktemp('precompute'),
               timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return Path(proc.stdout.strip().splitlines()[-1]), proc


@pytest.mark.slow
def test_precompute_into_the_cache(default_table):
    path, proc = default_table
    _no_traceback(proc.stderr)
    assert path.is_file() and path.is_relative_to(Path(os.environ['FST_ROS_CACHE']))
    assert re.search(r'^(built|loaded) ', proc.stdout + proc.stderr, re.M)
    assert '0-120.0 km/h' in proc.stdout + proc.stderr


@pytest.fixture(scope='module')
def user_table(tmp_path_factory):
    """The tools table's fst-precompute with every documented flag, --out FILE a new file."""
    out = tmp_path_factory.mktemp('user_table') / 'table.npz'
    words = substitute(all_options(doc(PRECOMPUTE_TABLE).argv), FILE=out)
    proc = run(words, cwd=out.parent, timeout=600)
    return out, words, proc


@pytest.mark.slow
def test_precompute_with_every_documented_flag(user_table):
    out, words, proc = user_table
    assert words[1:] == ['--out', str(out), '--max-kmh', '120', '--S', 'auto', '--tol', '1e-4']
    assert proc.returncode == 0, proc.stdout + proc.stderr
    _no_traceback(proc.stderr)
    assert proc.stdout.strip().splitlines()[-1] == str(out) and out.is_file()
    log = proc.stdout + proc.stderr
    assert f'built {out}' in log and '121 speeds 0-120.0 km/h' in log


TRAIN_FILE = REPO / 'config' / 'train_reference.yaml'


def _train_words(key, out):
    """The documented words, every [option] given: the word after --train is the train file,
    the one after --out ``out`` (both placeholders of the precompute line are spelled FILE)."""
    words = all_options(doc(key).argv)
    for i, w in enumerate(words[:-1]):
        if w == '--train':
            words[i + 1] = str(TRAIN_FILE)
        elif w == '--out':
            words[i + 1] = str(out)
    return words


@pytest.fixture(scope='module')
def train_table():
    """`fst-precompute --train` with every documented flag; --out FILE is the cache path of
    the default request, so `fst-dmf --train` then loads it instead of building it again."""
    from fst_ros.track.params import TrackParams
    from fst_ros.vehicle.params import TrainParams
    from fst_ros.vehicle.table import speed_grid
    from fst_ros.vehicle.train_table import cached_train_table_path
    out = cached_train_table_path(TrackParams.reference(), TrainParams.from_yaml(TRAIN_FILE),
                                  speed_grid(120 / 3.6, 1 / 3.6), 'auto', 1e-4)
    words = _train_words(PRECOMPUTE_TRAIN, out)
    proc = run(words, cwd=REPO, timeout=900)
    return out, words, proc


@pytest.mark.slow
def test_precompute_train_with_every_documented_flag(train_table):
    out, words, proc = train_table
    assert words[1:] == ['--train', str(TRAIN_FILE), '--out', str(out), '--max-kmh', '120',
                         '--S', 'auto', '--tol', '1e-4']
    assert proc.returncode == 0, proc.stdout + proc.stderr
    _no_traceback(proc.stderr)
    assert proc.stdout.strip().splitlines()[-1] == str(out) and out.is_file()
    assert '4 wheelset(s), 9 offsets, 121 speeds 0-120.0 km/h' in proc.stdout + proc.stderr


@pytest.mark.slow
def test_dmf_train(train_table, tmp_path):
    table, _, _ = train_table
    out = tmp_path / 'dmf_train'
    words = _train_words(DMF_TRAIN, out)
    assert words[1:] == ['--train', str(TRAIN_FILE), '--out', str(out), '--periods-at',
                         '40,80,120']
    proc = run(words, cwd=tmp_path, timeout=900)
    assert proc.returncode == 0, proc.stderr
    _no_traceback(proc.stderr)
    assert f'loaded {table}' in proc.stdout + proc.stderr
    rows = _csv(out / 'dmf_train_vs_speed.csv')
    assert list(rows[0]) == ['speed_kmh', 'wheelset', 'dmf_max', 'dmf_min',
                             'truncation_error_W', 'isolated_dmf_max', 'isolated_dmf_min']
    assert len(rows) == 121 * 4
    at120 = {r['wheelset']: (float(r['dmf_max']), float(r['dmf_min'])) for r in rows
             if float(r['speed_kmh']) == 120}
    assert at120['1'] == pytest.approx((1.00766, 0.99451), abs=2e-5)     # README
    # every DMF of the interaction table (docs/trains.md), to its 5 decimals
    readme = userdocs.containing('**What the interaction does.**').split(
        '**What the interaction does.**', 1)[1]
    table = re.findall(r'^\| (\d+) \| (.+) \|$', readme.split('\n\n- ', 1)[0], re.M)
    assert [int(k) for k, _ in table] == [20, 40, 60, 80, 100, 120]
    by = {(round(float(r['speed_kmh'])), r['wheelset']): r for r in rows}
    for kmh, cells in table:
        pairs = [tuple(float(x) for x in c.split(' / ')) for c in cells.split(' | ')]
        for j, pair in enumerate(pairs[:4]):
            r = by[int(kmh), str(j + 1)]
            assert pair == pytest.approx((float(r['dmf_max']), float(r['dmf_min'])), abs=6e-6)
        r = by[int(kmh), '1']
        assert pairs[4] == pytest.approx((float(r['isolated_dmf_max']),
                                          float(r['isolated_dmf_min'])), abs=6e-6)
    assert len(_csv(out / 'train_force_over_period.csv')) == 3 * 4 * 241
    for name in ('dmf_train_vs_speed', 'train_force_over_period'):
        assert (out / f'{name}.png').read_bytes()[:4] == b'\x89PNG'


@pytest.mark.slow
def test_precompute_out_file_is_used_by_the_node(user_table, workdir, procs, ros_domain_id):
    out, _, _ = user_table
    assert out.is_file()
    # the flags of the tools table are the defaults: `--out FILE` finds that very table
    proc = run(substitute(doc('fst-precompute --out FILE').argv, FILE=out), cwd=workdir)
    assert proc.returncode == 0, proc.stderr
    assert f'loaded {out}' in proc.stdout + proc.stderr
    node = procs(['predictor', '--ros-args', '-p', f'table_file:={out}'], cwd=workdir)
    assert node.wait_for(r'ready: .*\(table ' + re.escape(str(out)) + r'\)', 120), node.output
    assert node.signal(signal.SIGINT) == 0, node.output
    _no_traceback(node.output)


# -- the node ------------------------------------------------------------------------------------

#: the node's start-up line (logger ``fst_predictor``, ``train1.fst_predictor`` in a namespace)
READY = r'[\[.]fst_predictor\]: ready: '


def test_ros2_run_predictor_help(ament_prefix, tmp_path):
    proc = run(doc('ros2 run fst_ros predictor --help').argv, cwd=tmp_path, prefix=ament_prefix,
               timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith('usage: ros2 run fst_ros predictor')
    for name in ('layout_file', 'table_file', 'table_max_speed_kmh', 'record_bag'):
        assert f'  {name} (default' in proc.stdout


def test_live_node_fed_by_the_rate_replay(default_table, workspace, ament_prefix, procs,
                                          listener):
    """The README's quick start in sim time: the node with `use_sim_time:=true` and the
    installed track layout, fed by `ros2 bag play --clock <installed bag>` (played here by its
    faithful equivalent `fst-replay <that bag> --rate 2`: /clock from the bag's log times),
    `ros2 topic echo /contact_force` (this test's subscription)."""
    from geometry_msgs.msg import WrenchStamped
    from rosgraph_msgs.msg import Clock
    play = doc(BAG_PLAY).argv
    assert play[:4] == ['ros2', 'bag', 'play', '--clock'] and len(play) == 5
    assert (workspace / play[4] / 'metadata.yaml').is_file()
    echo = doc(TOPIC_ECHO).argv
    assert echo[:3] == ['ros2', 'topic', 'echo'] and len(echo) == 4
    clock = listener.collect(Clock, '/clock', best_effort=True)
    forces = listener.collect(WrenchStamped, echo[3])
    node = procs(doc(SIM_NODE).argv, cwd=workspace, prefix=ament_prefix)
    assert node.wait_for(READY, 120), node.output
    replay = procs(['fst-replay', play[4], '--rate', '2'], cwd=workspace)
    assert listener.wait_for(lambda: len(forces) >= 20, 60), (node.output, replay.output)
    time.sleep(3.0)
    assert replay.popen.poll() is None, replay.output           # still playing
    # /clock follows the bag's log times at twice the wall-clock rate
    (w0, c0), (w1, c1) = clock[len(clock) // 4], clock[-1]
    bag = lambda m: m.clock.sec + m.clock.nanosec * 1e-9        # noqa: E731
    assert w1 - w0 > 1.0 and bag(c1) - bag(c0) == pytest.approx(2 * (w1 - w0), rel=0.3)
    assert all(-f.wrench.force.z > 0.9 * 107910 for _, f in forces)
    replay.signal(signal.SIGINT)                    # its exit code: test_rate_replay_exits_0...
    assert node.signal(signal.SIGINT) == 0, node.output
    _no_traceback(node.output)


def test_rate_replay_exits_0_on_sigint(workdir, procs, listener):
    from rosgraph_msgs.msg import Clock
    clock = listener.collect(Clock, '/clock', best_effort=True)
    replay = procs(doc(RATE_REPLAY).argv, cwd=workdir)
    assert listener.wait_for(lambda: len(clock) > 50, 60), replay.output
    code = replay.signal(signal.SIGINT)
    assert code == 0, replay.output
    _no_traceback(replay.output)


def test_venv_predictor(default_table, workdir, procs, ros_domain_id):
    words = doc('.venv/bin/predictor --ros-args ...').argv
    assert words[0] == '.venv/bin/predictor'
    node = procs(words, cwd=workdir)
    assert node.wait_for(READY, 120), node.output
    assert node.signal(signal.SIGINT) == 0, node.output
    _no_traceback(node.output)


def _topics_of(listener, namespace, timeout=20):
    """(published, subscribed) topic names of fst_predictor in ``namespace``, once known."""
    node = listener.node
    result = {}

    def complete():
        try:
            pubs = {n for n, _ in node.get_publisher_names_and_types_by_node('fst_predictor',
                                                                             namespace)}
            subs = {n for n, _ in node.get_subscriber_names_and_types_by_node('fst_predictor',
                                                                              namespace)}
        except Exception:      # noqa: BLE001 - the node is not discovered yet
            return False
        result['pubs'], result['subs'] = pubs, subs
        return len(pubs) >= 3 and len(subs) >= 2
    assert listener.wait_for(complete, timeout), result
    return result['pubs'], result['subs']


def test_bare_node_name_and_topics(default_table, workdir, ament_prefix, procs, listener):
    node = procs(doc('ros2 run fst_ros predictor').argv, cwd=workdir, prefix=ament_prefix)
    assert node.wait_for(READY, 120), node.output
    pubs, subs = _topics_of(listener, '/')
    assert {'/contact_force', '/rail_displacement', '/diagnostics'} <= pubs
    assert {'/speed', '/position'} <= subs
    assert not pubs & {'/tf', '/tf_static'}     # msg_docs: `track` is not a TF frame
    assert node.signal(signal.SIGINT) == 0, node.output
    _no_traceback(node.output)


def test_node_namespace_and_remapping(default_table, workdir, ament_prefix, procs, listener):
    """msg_docs/README.md: `--ros-args -r __ns:=/train1` and `-r speed:=/tacho/speed` work."""
    ns = doc('--ros-args -r __ns:=/train1').argv
    remap = doc('-r speed:=/tacho/speed').argv
    node = procs(['ros2', 'run', 'fst_ros', 'predictor', *ns, *remap], cwd=workdir,
                 prefix=ament_prefix)
    assert node.wait_for(READY, 120), node.output
    pubs, subs = _topics_of(listener, '/train1')
    assert {'/train1/contact_force', '/train1/rail_displacement', '/diagnostics'} <= pubs
    assert subs >= {'/tacho/speed', '/train1/position'} and '/train1/speed' not in subs
    assert node.signal(signal.SIGINT) == 0, node.output


def test_ros2_run_with_the_installed_params_file(default_table, workspace, ament_prefix, procs,
                                                 ros_domain_id):
    """The README's `--params-file install/fst_ros/share/fst_ros/config/predictor.yaml`, from
    the workspace root (msg_docs/parameters.md names the flag)."""
    words = doc(PARAMS_NODE).argv
    assert (workspace / words[-1]).is_file()
    node = procs(words, cwd=workspace, prefix=ament_prefix)
    assert node.wait_for(READY, 120), node.output
    assert node.signal(signal.SIGINT) == 0, node.output
    _no_traceback(node.output)


def test_ros2_launch_line_names_the_installed_launch_file():
    """Every documented `ros2 launch fst_ros predictor.launch.xml name:=value` line: setup.py
    installs launch/*.xml to share/fst_ros/launch, and the file declares every argument the
    line gives."""
    import xml.etree.ElementTree as ET
    setup = (REPO / 'setup.py').read_text()
    assert "'launch'" in setup and 'launch/*' in setup, 'setup.py does not install launch/'
    lines = [c for c in documented() if c.startswith('ros2 launch')]
    assert set(lines) == {LAUNCH, *LAUNCH_LINES}
    for line in lines:
        words = doc(line).argv
        assert words[:3] == ['ros2', 'launch', 'fst_ros']
        path = REPO / 'launch' / words[3]
        declared = {a.get('name') for a in ET.parse(path).getroot().iter('arg')}
        given = [w.split(':=', 1)[0] for w in words[4:]]
        assert set(given) <= declared, (line, given, declared)
        assert {'params_file', 'namespace', 'use_sim_time', 'record_bag', 'autostart'} <= declared


def test_node_interrupted_while_building_its_table_exits_0(workdir, ament_prefix, procs,
                                                           ros_domain_id, tmp_path):
    """docs/node.md's node command on a cold cache builds the table first; SIGINT stops it."""
    node = procs(doc(LIVE_NODE).argv, cwd=workdir, prefix=ament_prefix,
                 FST_ROS_CACHE=str(tmp_path / 'cold_cache'))
    assert node.wait_for(r'building the harmonic table', 180), node.output
    code = node.signal(signal.SIGINT, timeout=15)
    assert code == 0, f'exit code {code} 15 s after SIGINT:\n{node.output[-2000:]}'
    assert 'Failed to publish log message' not in node.output


@pytest.fixture(scope='module')
def hs_replay(workdir):
    """docs/bags.md's offline replay of the high-speed run (builds the 0-320 km/h table)."""
    proc = run(doc(HS_REPLAY).argv, cwd=workdir, timeout=900)
    return workdir / 'out' / 'hs', proc


@pytest.mark.slow
def test_offline_replay_of_the_high_speed_run(hs_replay):
    out, proc = hs_replay
    assert proc.returncode == 0, proc.stdout + proc.stderr
    _no_traceback(proc.stderr)
    assert sorted(p.name for p in out.iterdir()) == [
        'hs_0.mcap', 'metadata.yaml', 'prediction.png', 'summary.json', 'summary.txt']
    summary = json.loads((out / 'summary.json').read_text())
    overall = summary['overall']
    assert overall['max_speed_kmh'] == pytest.approx(300, abs=1)
    assert summary['diagnostics']['clamped'] == 0            # the table reaches 320 km/h
    assert 1.2 < overall['dmf_max'] < 1.3 and 0.7 < overall['dmf_min'] < 0.8
    assert set(summary['sections']) == {'fst_high_speed', 'not floating slab'}


@pytest.mark.slow
def test_node_with_table_max_speed_320_comes_up(hs_replay, workdir, procs, ros_domain_id):
    """docs/bags.md's `-p table_max_speed_kmh:=320` (an integer literal) for the node."""
    param = next(w for w in doc(HS_REPLAY).argv if w.startswith('table_max_speed_kmh:='))
    # the invert table is not what this proves (its 0-320 km/h build took 25 s of the serial
    # phase): the node comes up on the documented harmonic table alone
    node = procs(['predictor', '--ros-args', '-p', param, '-p',
                  'layout_file:=bags/tracks/high_speed_run.yaml', '-p', 'invert.enabled:=false'],
                 cwd=workdir)
    assert node.wait_for(READY + r'.*0-320\.0 km/h', 400), node.output
    assert node.signal(signal.SIGINT) == 0, node.output
    _no_traceback(node.output)


# -- bags and replay ---------------------------------------------------------------------------

def _metadata(bag):
    import yaml
    return yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def test_bag_info(workdir, tmp_path):
    bag = workdir / 'bags' / 'underground_run'
    proc = run(substitute(doc('fst-bag info BAG').argv, BAG=bag), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    meta = _metadata(bag)
    assert re.search(rf'^Messages: +{meta["message_count"]}$', proc.stdout, re.M)
    for entry in meta['topics_with_message_count']:
        t = entry['topic_metadata']
        assert f'Topic: {t["name"]} | Type: {t["type"]} | Count: {entry["message_count"]}' \
            in proc.stdout


def test_bag_recover_truncated_bag(tmp_path):
    """A copy of the underground run in 64 KiB chunks, cut at 2/3 as a killed writer leaves it."""
    from fst_ros.bag import BagReader, BagWriter
    bag = tmp_path / 'underground_run'
    source = BagReader(REPO / 'bags' / 'underground_run')
    writer = BagWriter(bag, chunk_size=64 * 1024, flush_period_s=None)
    for topic in source.topics():
        writer.add_topic(topic.name, topic.type)
    for m in source.messages():
        writer.write(m.topic, m.data, m.log_time_ns)
    writer.close()
    words = substitute(doc('fst-bag recover BAG').argv, BAG=bag)
    intact = run(words, cwd=tmp_path)
    assert intact.returncode == 0 and 'nothing to do' in intact.stdout, intact.stderr
    mcap = bag / 'underground_run_0.mcap'
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) * 2 // 3])              # no summary, a partial chunk
    proc = run(words, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    n = int(re.search(r'recovered (\d+) messages', proc.stdout).group(1))
    assert 0 < n < _metadata(REPO / 'bags' / 'underground_run')['message_count']
    assert _metadata(bag)['message_count'] == n
    info = run(['fst-bag', 'info', str(bag), '--verify'], cwd=tmp_path)
    assert info.returncode == 0 and 'Verify:            OK' in info.stdout, info.stdout


def test_bag_recover_after_sigkill_of_a_recording_node(default_table, workdir, procs,
                                                        ros_domain_id, tmp_path):
    """docs/node.md: `record_bag:=DIR`, a SIGKILL, then `fst-bag recover DIR` finalises the file."""
    rec = tmp_path / 'rec'
    node = procs(['predictor', '--ros-args', '-p', f'record_bag:={rec}'], cwd=workdir)
    assert node.wait_for(READY, 120), node.output
    feeder = run(['fst-replay', 'bags/underground_run', '--rate', '5', '--until-s', '30',
                  '--no-progress'], cwd=workdir, timeout=120)
    assert feeder.returncode == 0, feeder.stderr
    time.sleep(2.0)                                          # > one chunk period (1 s)
    assert node.signal(signal.SIGKILL) == -signal.SIGKILL
    proc = run(substitute(doc('fst-bag recover DIR').argv, DIR=rec), cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    _no_traceback(proc.stderr)
    from fst_ros.bag import BagReader
    counts = {}
    for m in BagReader(rec).messages():
        counts[m.topic] = counts.get(m.topic, 0) + 1
    assert counts.get('/position', 0) > 100, counts
    assert counts['/contact_force'] == counts['/rail_displacement'] == counts['/position']
    info = run(['fst-bag', 'info', str(rec), '--verify'], cwd=tmp_path)
    assert info.returncode == 0, info.stdout + info.stderr


def test_offline_replay(default_table, workdir, tmp_path):
    bag, out = workdir / 'bags' / 'underground_run', tmp_path / 'out'
    proc = run(substitute(doc('fst-replay BAG --out OUT').argv, BAG=bag, OUT=out),
               cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    _no_traceback(proc.stderr)
    assert sorted(p.name for p in out.iterdir()) == [
        'metadata.yaml', 'out_0.mcap', 'prediction.png', 'summary.json', 'summary.txt']
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['overall']['outputs'] == 3403


def _tree(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob('*'))
            if p.is_file()}


def test_make_bags(tmp_path):
    """`fst-make-bags --out bags` (and bare, its default) rewrite the bundled bags exactly."""
    bundled = {k: v for k, v in _tree(REPO / 'bags').items() if k != 'README.md'}
    for key in (MAKE_BAGS, 'fst-make-bags'):
        cwd = tmp_path / key.replace(' ', '_')
        cwd.mkdir()
        proc = run(doc(key).argv, cwd=cwd, timeout=300)
        assert proc.returncode == 0, proc.stderr
        made = _tree(cwd / 'bags')
        assert sorted(made) == sorted(bundled), key
        assert [k for k in made if made[k] != bundled[k]] == [], key


def test_ros2_run_fst_demo(default_table, ament_prefix, tmp_path):
    """The installed fst-demo, from a fresh directory: it writes out/demo/ there."""
    proc = run(doc('ros2 run fst_ros fst-demo').argv, cwd=tmp_path, prefix=ament_prefix)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    _no_traceback(proc.stderr)
    out = tmp_path / 'out' / 'demo' / 'underground_run_predicted'
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['overall']['outputs'] == 3403
    assert (out / 'prediction.png').is_file() and (out / 'summary.txt').is_file()


# -- set-up commands -----------------------------------------------------------------------------

def test_make_demo():
    """`make demo` resolves to this venv's `python -m fst_ros.cli.demo` (make -n: nothing runs).

    The main job itself runs in tests/test_demo.py (in process) and through the installed
    executable in test_ros2_run_fst_demo; it is not run a third time here.
    """
    assert doc('make demo').argv == ['make', 'demo']
    # --no-print-directory and no MAKE* variables: the same output under `make test`
    proc = subprocess.run(['make', '--no-print-directory', '-n', 'demo'], cwd=REPO,
                          capture_output=True, text=True, timeout=60,
                          env={k: v for k, v in _env().items()
                               if k not in ('FST_VENV', 'MAKEFLAGS', 'MAKELEVEL', 'MFLAGS')})
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0] == 'scripts/bootstrap_env.sh'
    assert lines[-1] == f'{REPO}/.venv/bin/python -m fst_ros.cli.demo'
    assert Path(f'{REPO}/.venv/bin/python').parent.samefile(VENV_BIN)
    assert 'demo.main([' in (TESTS / 'test_demo.py').read_text()


def test_dependency_install_lines_pin_the_lock():
    """docs/dependencies.md's install lines (not run: they write outside the test scratch)
    install exactly the pins of requirements/top.txt, and name every package without a
    rosdep key that tests/test_dependencies.py states."""
    pins = dict(re.findall(r'^([A-Za-z0-9_.-]+)==(\S+)', (REPO / 'requirements' / 'top.txt')
                           .read_text(), re.M))
    lines = [c for c in documented() if ' pip install ' in c]
    assert len(lines) == 3
    named = set()
    for line in lines:
        for name, version in re.findall(r'(\S+)==(\S+)', line):
            assert pins.get(name) == version, (line, name, version, pins.get(name))
            named.add(name)
    assert named == {'mcap', 'threadpoolctl', 'rosbags', 'mcap-ros2-support', 'pytest-xdist'}


def test_make_test():
    """`make test` is the command .ci/run runs; running it here would recurse (skipped)."""
    assert doc('make test').argv == ['make', 'test']
    assert re.search(r'^make test\s*$', (REPO / '.ci' / 'run').read_text(), re.M)
    assert 'def test_ci_calls_the_readme_test_command' in (TESTS / 'test_readme.py').read_text()
    pytest.skip('make test runs this test suite: it cannot run inside it (recursion); .ci/run '
                'runs it, as tests/test_readme.py checks')


# -- physics command lines -----------------------------------------------------------------------

def _csv(path):
    import csv
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_track_figures(tmp_path):
    out = tmp_path / 'figures'
    proc = run(substitute(doc('fst-track-figures --out DIR').argv, DIR=out), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    _no_traceback(proc.stderr)
    for name in ('fig2_constant_moving_load', 'fig4_harmonic_moving_load_40kmh'):
        assert (out / f'{name}.png').read_bytes()[:4] == b'\x89PNG'
        assert len(_csv(out / f'{name}.csv')) > 100


@pytest.mark.slow
def test_dmf(tmp_path):
    out = tmp_path / 'dmf'
    proc = run(substitute(doc('fst-dmf --out DIR').argv, DIR=out), cwd=tmp_path, timeout=600)
    assert proc.returncode == 0, proc.stderr
    _no_traceback(proc.stderr)
    rows = _csv(out / 'dmf_vs_speed.csv')
    assert {r['zeta'] for r in rows} == {'0.1', '0.5'}
    speeds = sorted({float(r['speed_kmh']) for r in rows})
    assert speeds[0] == 0 and speeds[-1] == 300 and len(speeds) == 301
    at300 = {r['zeta']: (float(r['dmf_max']), float(r['dmf_min'])) for r in rows
             if float(r['speed_kmh']) == 300}
    assert at300['0.1'] == pytest.approx((1.235, 0.746), abs=2e-3)     # README
    assert (out / 'dmf_vs_speed.png').read_bytes()[:4] == b'\x89PNG'


def test_timedomain(tmp_path):
    out = tmp_path / 'td'
    proc = run(substitute(doc('fst-timedomain --speed 80 --out DIR').argv, DIR=out),
               cwd=tmp_path, timeout=600)
    assert proc.returncode == 0, proc.stderr
    _no_traceback(proc.stderr)
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['speed_kmh'] == 80
    assert (summary['dmf_max'], summary['dmf_min']) == pytest.approx((1.00939, 0.98797),
                                                                      abs=2e-5)   # README
    assert (out / 'run.png').is_file() and (out / 'run.csv').is_file()


# -- bad input: exit code 2, one line, no traceback ----------------------------------------------

NOT_A_DIR = 'not_a_dir'     # a regular file; "<it>/sub" cannot be created


#: (executable, arguments with {tmp} and {bag} filled in, regex the last stderr line must match,
#:  marks)
BAD_INPUT = [
    ('fst-track-figures', ['--out', '{tmp}/not_a_dir/sub'], NOT_A_DIR,
     []),
    ('fst-track-figures', ['--out', '{tmp}/out', '--track', '{tmp}/missing.yaml'],
     'missing.yaml', []),
    ('fst-dmf', ['--out', '{tmp}/out', '--max-kmh', '-5'], 'max-kmh', []),
    ('fst-dmf', ['--out', '{tmp}/not_a_dir/sub', '--max-kmh', '10', '--step-kmh', '10',
                 '--S', '2'], NOT_A_DIR,
     []),
    ('fst-precompute', ['--out', '{tmp}/x.npz', '--max-kmh', '-5'],
     r'--max-kmh .*positive.*-5 and 1 km/h', []),
    ('fst-precompute', ['--out', '{tmp}/not_a_dir/x.npz', '--max-kmh', '10', '--step-kmh',
                        '10', '--S', '2'], NOT_A_DIR,
     []),
    ('fst-dmf', ['--train', '{tmp}/missing.yaml', '--out', '{tmp}/out'], 'missing.yaml', []),
    ('fst-dmf', ['--train', '--periods-at', '-40', '--out', '{tmp}/out'], 'periods-at', []),
    ('fst-precompute', ['--train', '{tmp}/missing.yaml'], 'missing.yaml', []),
    ('fst-timedomain', ['--speed', 'fast', '--out', '{tmp}/td'], '--speed', []),
    ('fst-timedomain', ['--speed', '-80', '--out', '{tmp}/td'], r'--speed .*-80 km/h', []),
    ('fst-timedomain', ['--speed', '80', '--duration', '0.01', '--elements-per-slab', '12',
                        '--out', '{tmp}/not_a_dir/sub'], NOT_A_DIR,
     []),
    ('fst-bag', ['info', '{tmp}/missing_bag'], 'missing_bag', []),
    ('fst-roughness', ['--spectrum', 'iso9999', '--speed', '80', '--out', '{tmp}/r'],
     'known: iso3095', []),
    ('fst-roughness', ['--spectrum', 'iso3095', '--speed', '500', '--out', '{tmp}/r'],
     '400 km/h', []),

    ('fst-invert', ['--speed', '-40', '--out', '{tmp}/i'], r'--speed .*-40', []),
    ('fst-invert', ['--spectrum', 'iso9999', '--out', '{tmp}/i'], 'known: iso3095', []),
    ('fst-sweep', ['--grid', 'k3=1,2', '--out', '{tmp}/s'], "unknown parameter 'k3'", []),
    ('fst-sweep', ['--scheduler', 'tcp://127.0.0.1:1', '--connect-timeout', '1', '--out',
                   '{tmp}/s'], 'cannot reach the Dask scheduler at tcp://127.0.0.1:1 within 1 s',
     []),
    ('fst-precompute', ['--roughness', '--n-mu', '0'], r'--n-mu must be in 1\.\.256', []),
    ('fst-sweep', ['--grid', 'k2=25e6,50e6', '--speed', '60', '--out', '{tmp}/not_a_dir/sub'],
     NOT_A_DIR, []),
    ('fst-bag', ['recover', '{tmp}/missing_bag'], 'missing_bag', []),
    ('fst-replay', ['{tmp}/missing_bag', '--out', '{tmp}/out'], 'missing_bag', []),
    ('fst-replay', ['{bag}', '--out', '{tmp}/out', '-p', 'table_max_speed_kmh:=fast'],
     'table_max_speed_kmh', []),
    ('fst-replay', ['{tmp}/missing_bag', '--rate', '2'], 'missing_bag',
     []),
    ('fst-replay', ['{bag}', '--rate', '-1'], 'rate', []),
    ('fst-make-bags', ['--out', '{tmp}/not_a_dir/sub'], NOT_A_DIR,
     []),
    ('fst-make-bags', ['--out', '{tmp}/bags', '--only', 'no_such_run'], 'no_such_run', []),
    ('fst-demo', ['--out', '{tmp}/not_a_dir/sub'], NOT_A_DIR, []),
    ('predictor', ['--ros-args', '-p', 'layout_file:={tmp}/missing.yaml'], 'missing.yaml', []),
    ('predictor', ['--ros-args', '-p', 'table_max_sped_kmh:=320'], 'table_max_sped_kmh', []),
]


@pytest.mark.parametrize('exe, args, names', [
    pytest.param(exe, args, names, marks=marks,
                 id=f'{exe} {" ".join(args)}'.replace('{tmp}/', '').replace('{bag}', 'BAG'))
    for exe, args, names, marks in BAD_INPUT])
@pytest.mark.load_tolerant
def test_bad_input_is_one_line_and_exit_code_2(exe, args, names, tmp_path, ros_domain_id):
    (tmp_path / NOT_A_DIR).write_text('a file\n')
    argv = [a.format(tmp=tmp_path, bag=REPO / 'bags' / 'underground_run') for a in args]
    proc = run([exe, *argv], cwd=tmp_path, timeout=300)
    assert 'Traceback' not in proc.stderr + proc.stdout, proc.stderr[-3000:]
    assert proc.returncode == 2, (proc.returncode, proc.stdout[-1000:], proc.stderr[-1000:])
    last = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else ''
    assert re.search(names, last), f'last stderr line does not name the problem: {last!r}'

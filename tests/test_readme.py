"""The README's set-up block has exactly two commands and CI runs the test one; the user
documentation (README.md, docs/*.md: tests/userdocs.py) names real modules, paths and a
package-layout table that matches the tree, and its Python examples run."""
import re
from pathlib import Path

import userdocs

REPO = Path(__file__).resolve().parents[1]


def _setup_commands():
    text = (REPO / 'README.md').read_text()
    section = text.split('## Set-up: two commands', 1)[1]
    block = re.search(r'```sh\n(.*?)```', section, re.S).group(1)
    return [line.split('#', 1)[0].strip() for line in block.splitlines() if line.strip()]


def test_two_commands_main_job_and_tests():
    assert _setup_commands() == ['make demo', 'make test']


def test_ci_calls_the_readme_test_command():
    ci = (REPO / '.ci' / 'run').read_text()
    test_command = _setup_commands()[1]
    assert re.search(rf'^{re.escape(test_command)}\s*$', ci, re.M)


def test_make_targets_exist():
    makefile = (REPO / 'Makefile').read_text()
    for command in _setup_commands():
        target = command.split()[1]
        assert re.search(rf'^{target}:', makefile, re.M), target


def _layout_rows():
    """The paths named in the first column of the package-layout table (docs/)."""
    section = userdocs.section('Package layout')
    paths = []
    for line in section.splitlines():
        if line.startswith('| `'):
            paths += re.findall(r'`([^`]+)`', line.split('|')[1])
    return paths


def test_package_layout_table_matches_the_tree():
    """Every sub-package and top-level module of fst_ros is in the table, and nothing else."""
    package = REPO / 'fst_ros'
    tree = {f'fst_ros/{p.name}/' for p in package.iterdir() if (p / '__init__.py').is_file()}
    tree |= {f'fst_ros/{p.name}' for p in package.glob('*.py') if p.name != '__init__.py'}
    assert sorted(_layout_rows()) == sorted(tree)


def test_every_module_the_docs_name_exists():
    """`fst_ros.x.y` references in README, docs, msg_docs and bags/README name real
    modules/objects."""
    import importlib
    docs = [*userdocs.files(), REPO / 'bags' / 'README.md',
            *sorted((REPO / 'msg_docs').glob('*.md'))]
    names = {m for doc in docs for m in re.findall(r'`(fst_ros(?:\.\w+)+)`', doc.read_text())}
    missing = []
    for name in sorted(names):
        parts = name.split('.')
        for k in range(len(parts), 0, -1):
            try:
                obj = importlib.import_module('.'.join(parts[:k]))
            except ImportError:
                continue
            try:
                for attr in parts[k:]:
                    obj = getattr(obj, attr)
            except AttributeError:
                missing.append(name)
            break
        else:
            missing.append(name)
    assert names and not missing, missing


def test_python_api_examples_run(capsys):
    """Every ```python block of README.md and docs/*.md runs as shown (the trains' public
    API, roughness, the invert)."""
    blocks = [(path.relative_to(REPO).as_posix(), code) for path in userdocs.files()
              for code in re.findall(r'```python\n(.*?)```', path.read_text(), flags=re.S)]
    assert blocks, 'the documents show the public Python API'
    for name, code in blocks:
        exec(compile(code, name, 'exec'), {})
    out = capsys.readouterr().out
    assert '[[1.00' in out       # the DMF of wheelset 1


#: top-level directories whose files the documents name by path
_TOP = ('bags', 'config', 'docs', 'msg_docs', 'fst_ros', 'tests', 'benchmarks', 'scripts',
        'requirements', 'launch', 'viz', 'resource')
#: the installed share directory the README names (setup.py data_files mirror the tree)
_SHARE = ('install/fst_ros/', 'share/fst_ros/')
#: paths documented ahead of the branch that adds them (issue 24: the Foxglove/PlotJuggler
#: layouts); the test fails once one exists, so that its entry goes then
_PENDING = set()


def _documented_paths():
    """{(document, path)} of the backticked repository paths of the documents (README,
    docs, msg_docs, bags/README.md whose ``tracks/x.yaml`` are relative to bags/), the
    installed share directory mapped to the source tree."""
    found = set()
    for doc in [*userdocs.files(), *sorted((REPO / 'msg_docs').glob('*.md')),
                REPO / 'bags' / 'README.md']:
        for span in re.findall(r'`([^`\s]+)`', doc.read_text()):
            path = span.split(':=')[-1]                   # layout_file:=bags/tracks/x.yaml
            path = path.split('::')[0]                     # a pytest node id: its file
            for prefix in _SHARE:
                path = path[len(prefix):] if path.startswith(prefix) else path
            if ('/' not in path or path.startswith(('/', '~', '.'))
                    or re.search(r'[<>*{}]|\.\.\.|[A-Z]{3,}', path)):
                continue
            if doc.parent.name == 'bags' and path.split('/')[0] not in _TOP:
                path = 'bags/' + path
            if path.split('/')[0] in _TOP:
                found.add((doc.relative_to(REPO).as_posix(), path))
    return found


def test_every_path_the_docs_name_exists():
    """A renamed or moved file (bags/layouts -> bags/tracks) leaves no stale path behind."""
    paths = _documented_paths()
    assert {'bags/tracks/underground_run.yaml', 'bags/tracks/faulty_run_faults.yaml'} <= {
        p for _, p in paths}
    missing = sorted((doc, p) for doc, p in paths
                     if p not in _PENDING and not (REPO / p).exists())
    assert not missing, missing
    arrived = sorted(p for p in _PENDING if (REPO / p).exists())
    assert not arrived, f'now in the tree, remove from _PENDING: {arrived}'

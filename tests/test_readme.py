"""The README's set-up block has exactly two commands and CI runs the test one."""
import re
from pathlib import Path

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
    """The paths named in the first column of the README's package-layout table."""
    section = (REPO / 'README.md').read_text().split('## Package layout', 1)[1].split('\n## ')[0]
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
    """`fst_ros.x.y` references in README, msg_docs and bags/README name real modules/objects."""
    import importlib
    docs = [REPO / 'README.md', REPO / 'bags' / 'README.md',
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
    """Every ```python block of the README runs as shown (the trains' public API)."""
    text = (REPO / 'README.md').read_text()
    blocks = re.findall(r'```python\n(.*?)```', text, flags=re.S)
    assert blocks, 'the README shows the public Python API'
    for code in blocks:
        exec(compile(code, 'README.md', 'exec'), {})
    out = capsys.readouterr().out
    assert '[[1.00' in out       # the DMF of wheelset 1

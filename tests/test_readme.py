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

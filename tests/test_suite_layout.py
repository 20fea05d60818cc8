"""The suite itself: any subset of it collects, whatever conftest is imported first.

Test modules are not packages (pytest's default ``prepend`` import mode), so every
``conftest.py`` is imported as the module ``conftest``: ``from conftest import X`` takes
whichever came first on the path (``tests/vehicle/conftest.py`` when that directory is named
first) and a subset of the suite then fails to collect. Shared values live in fixtures or are
computed where they are used.
"""
import re
import subprocess
import sys
from pathlib import Path

TESTS = Path(__file__).resolve().parent
IMPORTS_CONFTEST = re.compile(r'^\s*(from\s+conftest\s+import|import\s+conftest\b)', re.M)


def test_no_test_module_imports_a_conftest():
    offenders = [str(p.relative_to(TESTS)) for p in sorted(TESTS.rglob('*.py'))
                 if IMPORTS_CONFTEST.search(p.read_text())]
    assert offenders == []


def test_every_directory_collects_with_its_conftest_first():
    """Each test directory named before the top level one (reverse order), in one run: the
    subdirectories' conftests are imported first, as in ``pytest tests/vehicle tests/invert``."""
    dirs = sorted((str(d) for d in TESTS.iterdir()
                   if d.is_dir() and any(d.glob('test_*.py'))), reverse=True)
    run = subprocess.run([sys.executable, '-m', 'pytest', '--collect-only', '-q',
                          '-p', 'no:cacheprovider', *dirs], cwd=TESTS.parent,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert re.search(r'^\d+ tests collected', run.stdout, re.M), run.stdout[-500:]

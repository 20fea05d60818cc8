"""The user documentation the doc tests read: README.md and docs/*.md (one file per subject).

The README is short (set-up, the ROS 2 quick start, the command-line tools); the physics,
validation, node and tool sections live in docs/. A test that checks a documented command or
number finds its text with :func:`section` (by heading, in whichever file holds it) or
:func:`text` (every file), so a section can move between files without its test changing.
msg_docs/*.md (the node's topics and parameters) and bags/README.md are read by their own
tests.
"""
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
README = REPO / 'README.md'
DOCS_DIR = REPO / 'docs'


def files():
    """README.md, then docs/*.md in name order."""
    return [README, *sorted(DOCS_DIR.glob('*.md'))]


def text():
    """Every file's text, joined by blank lines."""
    return '\n\n'.join(p.read_text() for p in files())


def _headings(lines):
    """(line index, level, title) of the markdown headings outside fenced blocks."""
    out, fence = [], False
    for i, line in enumerate(lines):
        if line.lstrip().startswith('```'):
            fence = not fence
        m = None if fence else re.match(r'^(#+) (.*?)\s*$', line)
        if m:
            out.append((i, len(m.group(1)), m.group(2)))
    return out


def section(title):
    """The text of the one section whose heading starts with ``title`` (any level, any file):
    its heading line to the next heading of the same or a higher level (or the file's end).
    Fails unless exactly one heading in all the files matches."""
    found = []
    for path in files():
        lines = path.read_text().splitlines(keepends=True)
        heads = _headings(lines)
        for k, (i, level, name) in enumerate(heads):
            if name.startswith(title):
                end = next((j for j, lv, _ in heads[k + 1:] if lv <= level), len(lines))
                found.append((path, ''.join(lines[i:end])))
    assert len(found) == 1, f'heading {title!r}: found in {[str(p) for p, _ in found]}'
    return found[0][1]


def containing(marker):
    """The text of the one file that contains ``marker`` (fails unless exactly one does)."""
    hits = [p for p in files() if marker in p.read_text()]
    assert len(hits) == 1, f'{marker!r}: found in {[str(p) for p in hits]}'
    return hits[0].read_text()

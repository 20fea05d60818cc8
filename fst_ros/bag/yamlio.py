"""YAML text as yaml-cpp's ``YAML::Dump`` writes it, from a PyYAML ``SafeDumper`` subclass.

rosbag2 writes ``metadata.yaml``, the channel metadata ``offered_qos_profiles`` and the
``rosbag2`` Metadata record with yaml-cpp.  PyYAML's defaults differ from it in five ways,
each changed here: sequences are indented under their key (PyYAML puts them level with it),
None is ``~`` (PyYAML: ``null``), a string is plain only when it reads back as the same string
and uses only ``[A-Za-z0-9_/.- ]`` (else it is double-quoted: ``""`` for the empty string),
double-quoted text escapes only ``"``, ``\\``, newline, tab and non-printable characters (as
``\\xNN``, ``\\uNNNN``, ``\\UNNNNNNNN``), lines are never folded, keys are always simple
(never ``? key``), and there is no final newline (nor PyYAML's ``...`` after a bare scalar).
Mappings keep their insertion order.  Floats and other types are refused (TypeError): the
rosbag2 maps hold only str, int, bool, None, lists and maps.
"""
from __future__ import annotations

import functools
import re

import yaml

__all__ = ['safe_load', 'yaml_dump', 'yaml_problem']

_PLAIN_RE = re.compile(r'[A-Za-z0-9_/]([A-Za-z0-9_/.\- ]*[A-Za-z0-9_/.\-])?')
_NEVER_FOLD = 1 << 30


#: libyaml's parser when PyYAML has it (the same documents, 10x faster than pure Python)
_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)


def safe_load(text):
    """The YAML document ``text`` as plain Python data (``yaml.safe_load``, with libyaml's
    parser when available); raises ``yaml.YAMLError``."""
    return yaml.load(text, Loader=_LOADER)


@functools.lru_cache(maxsize=4096)
def _plain_ok(text):
    """Return True if ``text`` may be written as a plain scalar (reads back as itself)."""
    if not _PLAIN_RE.fullmatch(text):
        return False
    try:
        return yaml.safe_load(text) == text
    except yaml.YAMLError:
        return False


@functools.lru_cache(maxsize=4096)
def _escape(text):
    """Return the body of the double-quoted form of ``text`` (without the quotes)."""
    out = []
    for ch in text:
        code = ord(ch)
        if ch in '"\\':
            out.append('\\' + ch)
        elif ch == '\n':
            out.append('\\n')
        elif ch == '\t':
            out.append('\\t')
        elif ch.isprintable():
            out.append(ch)
        elif code < 0x100:
            out.append(f'\\x{code:02x}')
        elif code < 0x10000:
            out.append(f'\\u{code:04x}')
        else:
            out.append(f'\\U{code:08x}')
    return ''.join(out)


@functools.lru_cache(maxsize=4096)
def _analyze(scalar):
    """PyYAML's ScalarAnalysis of ``scalar`` (depends only on it: allow_unicode is always on)."""
    return yaml.emitter.Emitter.analyze_scalar(_ANALYZER, scalar)


class YamlCppDumper(yaml.SafeDumper):
    """SafeDumper writing yaml-cpp's block style (see the module docstring)."""

    def increase_indent(self, flow=False, indentless=False):
        """Indent block sequences under their mapping key, as yaml-cpp does."""
        return super().increase_indent(flow, False)

    def check_simple_key(self):
        """Write every scalar key as ``key:`` (PyYAML uses ``? key`` for long or empty ones)."""
        if isinstance(self.event, yaml.ScalarEvent):
            return True
        return super().check_simple_key()

    def write_double_quoted(self, text, split=True):
        """Write ``"text"`` with yaml-cpp's escapes, on one line."""
        self.write_indicator('"', True)
        data = _escape(text)
        self.column += len(data)
        self.stream.write(data)
        self.write_indicator('"', False)

    def analyze_scalar(self, scalar):
        """PyYAML's analysis of ``scalar``, cached (the same few strings recur every second)."""
        return _analyze(scalar)

    def ignore_aliases(self, data):
        """Never write anchors and aliases (the same map may appear twice)."""
        return True

    def represent_str(self, data):
        """A plain scalar when unambiguous, else double-quoted."""
        return self.represent_scalar('tag:yaml.org,2002:str', data,
                                     style=None if _plain_ok(data) else '"')

    def represent_none(self, data):
        """``~``, as yaml-cpp writes a null."""
        return self.represent_scalar('tag:yaml.org,2002:null', '~')

    def represent_undefined(self, data):
        """Refuse what rosbag2's metadata never holds (floats, objects)."""
        raise TypeError(f'cannot write {type(data).__name__} to YAML')


_ANALYZER = YamlCppDumper(None, allow_unicode=True)
YamlCppDumper.add_representer(str, YamlCppDumper.represent_str)
YamlCppDumper.add_representer(type(None), YamlCppDumper.represent_none)
YamlCppDumper.add_representer(tuple, YamlCppDumper.represent_list)
YamlCppDumper.add_representer(float, YamlCppDumper.represent_undefined)
YamlCppDumper.add_representer(None, YamlCppDumper.represent_undefined)


def yaml_dump(node):
    """Return ``node`` as YAML text the way yaml-cpp's ``YAML::Dump`` writes it (no final EOL).

    ``node``: str, int, bool, None, or lists/tuples and dicts of them.  Raises TypeError for
    anything else.
    """
    text = yaml.dump(node, Dumper=YamlCppDumper, default_flow_style=False, sort_keys=False,
                     allow_unicode=True, width=_NEVER_FOLD, indent=2)
    if text.endswith('\n...\n'):        # PyYAML's document end after a bare plain scalar
        text = text[:-4]
    return text[:-1]


def yaml_problem(exc):
    """Return a YAMLError as one line: the problem and where ('line 3, column 7')."""
    mark = getattr(exc, 'problem_mark', None)
    problem = getattr(exc, 'problem', None) or str(exc).split('\n')[0]
    return f'{problem} (line {mark.line + 1}, column {mark.column + 1})' if mark else problem

"""Reading launch/*.launch.xml without the `launch` package (not installable here), for tests.

The launch_ros XML frontend (Jazzy): ``<launch>`` holding ``<arg name default description>``
and ``<node pkg exec name namespace output>`` with ``<param name value/>`` and
``<param from=FILE/>``; substitutions ``$(var NAME)`` and ``$(find-pkg-share PKG)``.
"""
import re
import xml.etree.ElementTree as ET

#: the elements and attributes the shipped launch file may use (a subset of launch_ros's)
ALLOWED = {'launch': set(), 'arg': {'name', 'default', 'description'},
           'node': {'pkg', 'exec', 'name', 'namespace', 'output'},
           'param': {'name', 'value', 'from'}}
SUBST = re.compile(r'\$\((?P<kind>[a-z-]+) (?P<arg>[^()$ ]+)\)')


def parse(path):
    """(root, {arg name: default}, [node element]); AssertionError on anything outside
    :data:`ALLOWED`."""
    root = ET.parse(path).getroot()
    assert root.tag == 'launch', root.tag
    for el in root.iter():
        assert el.tag in ALLOWED, f'{path}: element <{el.tag}>'
        assert set(el.attrib) <= ALLOWED[el.tag], f'{path}: <{el.tag} {sorted(el.attrib)}>'
    args = {a.get('name'): a.get('default') for a in root.findall('arg')}
    for a in root.findall('arg'):
        assert a.get('name') and a.get('description'), a.attrib
    return root, args, root.findall('node')


def substitutions(root):
    """[(kind, argument)] of every $(...) in an attribute value."""
    found = []
    for el in root.iter():
        for value in el.attrib.values():
            found += [(m['kind'], m['arg']) for m in SUBST.finditer(value)]
            rest = SUBST.sub('', value)
            assert '$(' not in rest, f'unparsed substitution in {value!r}'
    return found


def expand(value, args, share):
    """``value`` with $(var) replaced by the args' defaults and $(find-pkg-share PKG) by
    ``share(PKG)``."""
    def one(m):
        if m['kind'] == 'var':
            return args[m['arg']]
        assert m['kind'] == 'find-pkg-share', m[0]
        return str(share(m['arg']))
    for _ in range(5):                          # a default may hold a substitution
        new = SUBST.sub(one, value)
        if new == value:
            return value
        value = new
    return value

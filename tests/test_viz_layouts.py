"""viz/: the shipped Foxglove and PlotJuggler layouts name only topics the node publishes
(fst_ros.msgs.topics) and fields their ROS message classes have, show every series the issue
asks for, and turn the z-up forces (REP 103: negative) into compression-positive series,
checked by evaluating each series on the bytes the node publishes."""
import importlib
import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from fst_ros.msgs import payloads, topics
from fst_ros.predict.invert import InvertLoad, first_slot, slot_names
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.params import TrainParams

REPO = Path(__file__).resolve().parents[1]
FOXGLOVE = REPO / 'viz' / 'foxglove_layout.json'
PLOTJUGGLER = REPO / 'viz' / 'plotjuggler_layout.xml'
#: wheelsets of the reference train (config/train_reference.yaml): 4 per car
N_WHEELSETS = 4 * TrainParams.reference().n_cars
L = TrackParams.reference().L
#: relative slot names that can exist (the behind end depends on the table; 30 is generous)
SLOTS = slot_names(-30, first_slot(L))


def _known_topics():
    """{absolute name: type} of everything the node publishes or subscribes."""
    known = {t.absolute: t.type for t in topics.TOPICS.values()}
    known.update({t.absolute: t.type for t in topics.wheelset_topics(N_WHEELSETS).values()})
    known.update({t.absolute: t.type for t in topics.INVERT_TOPICS.values()})
    return known


KNOWN = _known_topics()
#: topic -> field path whose value is a force (or deflection) z up, shown negated
Z_UP = {'/contact_force': 'wrench.force.z', '/rail_displacement': 'point.z',
        '/invert/total_force': 'wrench.force.z', '/invert/slab_forces_relative': 'effort'}
Z_UP.update({t.absolute: 'wrench.force.z' for t in topics.wheelset_topics(N_WHEELSETS).values()
             if t.type == topics.FORCE_TYPE})
NUMERIC = {'double', 'float', 'int8', 'uint8', 'int16', 'uint16', 'int32', 'uint32', 'int64',
           'uint64', 'octet', 'boolean'}


def _msg_class(type_name):
    """The rosidl Python class of 'pkg/msg/Type' or 'pkg/Type'."""
    parts = type_name.split('/')
    return getattr(importlib.import_module(f'{parts[0]}.msg'), parts[-1])


def _field_type(cls_or_type, field):
    """The rosidl type string of ``field`` of a message class (KeyError if absent)."""
    return cls_or_type.get_fields_and_field_types()[field]


def resolve(type_name, fields):
    """The leaf type of the field path ``fields`` [(name, index or None)] in ``type_name``;
    AssertionError when a field does not exist or an index is not on a sequence."""
    cls = _msg_class(type_name)
    leaf = None
    for i, (name, index) in enumerate(fields):
        types = cls.get_fields_and_field_types()
        assert name in types, f'{type_name}: no field {name!r} (has {sorted(types)})'
        leaf = types[name]
        if index is not None:
            m = re.fullmatch(r'sequence<(.+?)(?:, \d+)?>|(.+)\[\d+\]', leaf)
            assert m, f'{name} is {leaf}, not a sequence'
            leaf = m.group(1) or m.group(2)
        if i < len(fields) - 1:
            assert '/' in leaf, f'{name} is {leaf}: it has no fields'
            cls = _msg_class(leaf)
    return leaf


# -- Foxglove -----------------------------------------------------------------------------------

FOX_PATH = re.compile(r'(?P<topic>/[A-Za-z0-9_/]+)\.(?P<fields>[A-Za-z0-9_.\[\]]+?)'
                      r'(?P<mods>(?:\.@[a-z]+)*)')
FOX_MODIFIERS = {'negative', 'abs'}


def _foxglove():
    return json.loads(FOXGLOVE.read_text())


def _fox_paths(doc):
    """(panel id, path) of every Plot series."""
    return [(pid, p['value']) for pid, cfg in doc['configById'].items()
            if pid.startswith('Plot!') for p in cfg['paths']]


def _parse_fox(path):
    m = FOX_PATH.fullmatch(path)
    assert m, path
    fields = []
    for part in m['fields'].split('.'):
        f = re.fullmatch(r'([A-Za-z0-9_]+)(?:\[(\d+)\])?', part)
        assert f, (path, part)
        fields.append((f[1], None if f[2] is None else int(f[2])))
    mods = [x for x in m['mods'].split('.@') if x]
    return m['topic'], fields, mods


def _tree_leaves(node):
    if isinstance(node, str):
        return [node]
    assert set(node) >= {'first', 'second', 'direction'}, node
    assert node['direction'] in ('row', 'column')
    return _tree_leaves(node['first']) + _tree_leaves(node['second'])


def test_foxglove_layout_panels_are_all_in_the_tree():
    doc = _foxglove()
    assert set(doc) >= {'configById', 'layout', 'globalVariables', 'userNodes'}
    assert sorted(_tree_leaves(doc['layout'])) == sorted(doc['configById'])
    kinds = {pid.split('!')[0] for pid in doc['configById']}
    assert kinds == {'Plot', 'DiagnosticSummary', 'DiagnosticStatusPanel'}
    for pid, cfg in doc['configById'].items():
        if pid.startswith('Diagnostic'):
            assert cfg['topicToRender'] == topics.TOPICS['diagnostics'].absolute
            assert KNOWN[cfg['topicToRender']] == topics.DIAGNOSTICS_TYPE
        else:
            assert cfg['xAxisVal'] == 'timestamp' and cfg['paths']


def test_foxglove_paths_name_real_topics_and_fields():
    paths = _fox_paths(_foxglove())
    shown = set()
    for _, path in paths:
        topic, fields, mods = _parse_fox(path)
        assert topic in KNOWN, f'{path}: unknown topic {topic}'
        assert resolve(KNOWN[topic], fields) in NUMERIC, path
        assert set(mods) <= FOX_MODIFIERS, path
        shown.add(topic)
    wanted = {'/speed', '/contact_force', '/rail_displacement', '/invert/total_force',
              '/invert/slab_forces_relative'}
    wanted |= {f'/wheelset_{j}/contact_force' for j in range(1, N_WHEELSETS + 1)}
    assert shown == wanted


def _evaluate(msg, fields, mods=()):
    value = msg
    for name, index in fields:
        value = getattr(value, name)
        if index is not None:
            value = value[index]
    for mod in mods:
        value = {'negative': lambda v: -v, 'abs': abs}[mod](value)
    return float(value)


def _published():
    """{topic: deserialized message} of what the node publishes for a wheel pressing the
    rail with 100 kN (deflection 1 mm down), a slab pressing the invert with 40 kN under
    the leading wheelset and 60 kN in total."""
    from rclpy.serialization import deserialize_message
    out = SimpleNamespace(stamp=10 ** 9, force=1.0e5, rail_displacement=1.0e-3, chainage=10.0)
    force, disp = payloads.output_payloads(out, 'track')
    k_hi = first_slot(L)
    n = k_hi + 15
    slot_forces = np.zeros(n)
    slot_forces[k_hi], slot_forces[k_hi + 1] = 4.0e4, 2.0e4      # slab_+0, slab_-1
    joints = np.full(n, np.nan)
    joints[k_hi], joints[k_hi + 1] = 6.0, 0.0
    out.invert = InvertLoad(('A/0', 'A/1'), np.array([0.0, 6.0]), np.array([2.0e4, 4.0e4]),
                            6.0e4, 'A', slot_names(k_hi - n + 1, k_hi), slot_forces, joints)
    js, total = payloads.invert_payloads(out, 'track')
    rel = payloads.invert_relative_payload(out, 'track')
    raw = {'/contact_force': force, '/rail_displacement': disp, '/invert/total_force': total,
           '/invert/slab_forces_relative': rel}
    raw.update({t.absolute: force for t in topics.wheelset_topics(N_WHEELSETS).values()
                if t.type == topics.FORCE_TYPE})
    return {name: deserialize_message(data, _msg_class(KNOWN[name]))
            for name, data in raw.items()}


#: what each z-up series must read in the layouts (compression / down positive)
EXPECTED = {'/contact_force': 1.0e5, '/rail_displacement': 1.0e-3, '/invert/total_force': 6.0e4,
            '/invert/slab_forces_relative': 4.0e4}


def _expected(topic):
    return EXPECTED.get(topic, 1.0e5)


def test_foxglove_shows_compression_positive():
    msgs = _published()
    for _, path in _fox_paths(_foxglove()):
        topic, fields, mods = _parse_fox(path)
        if topic not in Z_UP:
            continue
        assert msgs[topic] is not None
        raw = _evaluate(msgs[topic], fields)
        assert raw < 0, (path, raw)                              # on the wire: z up
        assert _evaluate(msgs[topic], fields, mods) == pytest.approx(_expected(topic)), path


def test_foxglove_slab_index_is_slab_plus_0():
    """Foxglove selects array entries by index: effort[k_hi] is 'slab_+0' for the reference
    slab length, whatever the table (first_slot)."""
    msg = _published()['/invert/slab_forces_relative']
    for pid, cfg in _foxglove()['configById'].items():
        for p in cfg.get('paths', ()):
            topic, fields, _ = _parse_fox(p['value'])
            if topic == '/invert/slab_forces_relative':
                (name, index), = fields
                assert name == 'effort' and msg.name[index] == 'slab_+0' in p['label']


# -- PlotJuggler --------------------------------------------------------------------------------

def _plotjuggler():
    return ET.parse(PLOTJUGGLER).getroot()


def _pj_series(series):
    """(topic, fields, joint name or None) of a PlotJuggler ROS 2 series name: the topic,
    then the fields joined by '/'; a JointState gives <topic>/<name>/<position|effort>."""
    topic = max((t for t in KNOWN if series.startswith(t + '/')), key=len, default=None)
    assert topic is not None, f'{series}: no known topic'
    rest = series[len(topic) + 1:].split('/')
    if KNOWN[topic] == topics.SLAB_FORCES_TYPE:
        *name, leaf = rest
        name = '/'.join(name)
        assert leaf in ('position', 'velocity', 'effort'), series
        assert name in SLOTS, f'{series}: {name!r} is not a fixed slot name'
        return topic, [(leaf, 0)], name
    return topic, [(f, None) for f in rest], None


def _snippets(root):
    return {s.get('name'): s for s in root.iter('snippet')}


def test_plotjuggler_layout_structure():
    root = _plotjuggler()
    assert root.tag == 'root'
    plots = root.findall('./tabbed_widget/Tab/Container/DockSplitter/DockArea/plot')
    assert len(plots) == 4
    assert all(p.findall('curve') for p in plots)
    splitter = root.find('./tabbed_widget/Tab/Container/DockSplitter')
    assert int(splitter.get('count')) == len(splitter.findall('DockArea')) \
        == len(splitter.get('sizes').split(';'))
    selected = root.find(".//plugin[@ID='ROS2 Topic Subscriber']/selected_topics")
    chosen = selected.get('value').split(';')
    assert set(chosen) <= set(KNOWN) and '/diagnostics' in chosen


def test_plotjuggler_curves_name_real_topics_and_fields():
    root = _plotjuggler()
    snippets = _snippets(root)
    shown = set()
    for curve in root.iter('curve'):
        name = curve.get('name')
        if name in snippets:
            name = snippets[name].findtext('linked_source')
        topic, fields, joint = _pj_series(name)
        if joint is None:
            assert resolve(KNOWN[topic], fields) in NUMERIC, name
        else:
            assert resolve(KNOWN[topic], fields) == 'double'
        shown.add(topic)
    wanted = {'/speed', '/contact_force', '/rail_displacement', '/invert/total_force',
              '/invert/slab_forces_relative'}
    wanted |= {f'/wheelset_{j}/contact_force' for j in range(1, N_WHEELSETS + 1)}
    assert shown == wanted
    for snippet in snippets.values():               # every derived series is plotted
        assert any(c.get('name') == snippet.get('name') for c in root.iter('curve'))


def test_plotjuggler_shows_compression_positive():
    """Every z-up series is plotted through a snippet `return -value` (PlotJuggler's Lua
    custom function of one source), evaluated here on the published bytes."""
    root = _plotjuggler()
    snippets = _snippets(root)
    msgs = _published()
    for curve in root.iter('curve'):
        name = curve.get('name')
        source = snippets[name].findtext('linked_source') if name in snippets else name
        topic, fields, joint = _pj_series(source)
        if topic not in Z_UP:
            continue
        assert name in snippets, f'{name}: a z-up series plotted raw'
        assert snippets[name].findtext('function').strip() == 'return -value'
        msg = msgs[topic]
        if joint is not None:
            fields = [(fields[0][0], list(msg.name).index(joint))]
        raw = _evaluate(msg, fields)
        assert raw < 0 and -raw == pytest.approx(_expected(topic)), name

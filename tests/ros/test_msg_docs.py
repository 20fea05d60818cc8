"""msg_docs/ matches what the node declares: topics, types, parameters and defaults."""
import re
from pathlib import Path

from fst_ros.predict.parameters import node_parameters, physical_parameters
from fst_ros.msgs.topics import INVERT_TOPICS, TOPICS, WHEELSET_TOPICS, wheelset_topics
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.params import TrainParams, VehicleParams

DOCS = Path(__file__).resolve().parents[2] / 'msg_docs'


def _index_rows():
    text = (DOCS / 'README.md').read_text()
    return re.findall(r'^\| `([^`]+)` \| `([^`]+)` \| (\w+)[^|]*\| \[([^\]]+)\]', text, re.M)


def test_every_topic_has_a_page_with_its_type():
    rows = _index_rows()
    documented = {(topic, typ, direction) for topic, typ, direction, _ in rows}
    declared = {(t.name, t.type, t.direction) for t in TOPICS.values()}
    declared |= {(t.name, t.type, t.direction) for t in WHEELSET_TOPICS.values()}
    declared |= {(t.name, t.type, t.direction) for t in INVERT_TOPICS.values()}
    assert documented == declared
    for topic, typ, _, page in rows:
        text = (DOCS / page).read_text()
        assert re.search(rf'\*\*Topic:\*\* `{re.escape(topic)}`', text), page
        assert re.search(rf'\*\*Type:\*\* `{re.escape(typ)}`', text), page
        for key in ('QoS', 'Rate', 'Frame'):
            assert f'**{key}:**' in text, (page, key)


def _param_rows():
    text = (DOCS / 'parameters.md').read_text()
    return {name: (default, unit) for name, default, unit in
            re.findall(r'^\| `([^`]+)` \| `([^`]*)` \| ([^|]+) \|', text, re.M)}


def test_parameter_page_lists_every_parameter_with_default_and_unit():
    rows = _param_rows()
    expected = {}
    for r in node_parameters():
        default = 'true' if r.default is True else 'false' if r.default is False else \
            '""' if r.default == '' else (f'{r.default:g}' if isinstance(r.default, float)
                                                else str(r.default))
        expected[r.name] = (default, r.unit or '-')
    for name, value, unit, _ in physical_parameters(TrackParams.reference(),
                                                    VehicleParams.reference()):
        expected[name] = (f'{value:g}' if isinstance(value, float) else str(value), unit or '-')
    for name, value, unit, _ in physical_parameters(TrackParams.reference(),
                                                    TrainParams.reference()):
        expected[name] = (f'{value:g}' if isinstance(value, float) else str(value), unit or '-')
    assert {k: (d, u.strip()) for k, (d, u) in rows.items()} == expected


def test_wheelset_topics_expand_the_documented_template():
    """wheelset_<j>/... of the index stands for wheelset_1/... .. wheelset_n/... (one car: 4)."""
    names = [t.name for t in wheelset_topics(4).values()]
    assert names == [f'wheelset_{j}/{leaf}' for j in range(1, 5)
                     for leaf in ('contact_force', 'rail_displacement')]
    assert all(t.direction == 'out' for t in wheelset_topics(2).values())


def test_frames_section_says_where_every_force_acts():
    """msg_docs/README.md, *Frames and points of action*: `track` is not a TF frame, and the
    table names every force output (WrenchStamped, JointState efforts), whose pages link it."""
    text = (DOCS / 'README.md').read_text()
    section = text.split('## Frames and points of action', 1)[1].split('\n## ', 1)[0]
    assert 'not a TF frame' in section and '`/tf`' in section
    rows = re.findall(r'^\| `([^`]+)`', section, re.M)
    forces = {t.name for t in (*TOPICS.values(), *WHEELSET_TOPICS.values(),
                               *INVERT_TOPICS.values())
              if t.direction == 'out' and t.type in ('geometry_msgs/msg/WrenchStamped',
                                                    'sensor_msgs/msg/JointState')}
    template = {re.sub(r'wheelset_\d+/', 'wheelset_<j>/', n) for n in forces}
    assert template <= set(rows), template - set(rows)
    for _, _, _, page in _index_rows():
        page_text = (DOCS / page).read_text()
        if 'WrenchStamped' in page_text and 'out' in page_text:
            assert '#frames-and-points-of-action' in page_text, page

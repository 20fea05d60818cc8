"""The predictor's parameter descriptors, ``--help`` text and one-line errors (rclpy-side;
the parameter table itself is :func:`fst_ros.predict.parameters.node_parameters`)."""
from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from fst_ros.msgs import topics
from fst_ros.msgs.topics import TOPICS
from fst_ros.predict.parameters import node_parameters


#: rcl's errors (malformed --ros-args, invalid names, bad QoS override values). Their class
#: (``RCLError``) has no public name in rclpy (only the private
#: ``rclpy.impl.implementation_singleton``); it subclasses RuntimeError, which is caught.
RCLError = RuntimeError


class StartCancelled(Exception):
    """Configure was cancelled: SIGINT/SIGTERM (or a shut-down context) came while the tables were being built."""


def descriptor(desc, unit, lower=None, upper=None, choices=(), read_only=True):
    """ParameterDescriptor: description with the unit, choices in additional_constraints,
    the numeric range as integer_range or floating_point_range."""
    text = f'{desc} [{unit}]' if unit and unit != '-' else desc
    d = ParameterDescriptor(description=text, read_only=read_only)
    if choices:
        d.additional_constraints = f'one of: {", ".join(choices)}'
    if lower is not None and isinstance(lower, int) and isinstance(upper, int):
        d.integer_range = [IntegerRange(from_value=lower, to_value=upper, step=1)]
    elif lower is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(lower),
                                                     to_value=float(upper), step=0.0)]
    return d


def print_help(doc):
    """Print the ``predictor --help`` text: usage, the first paragraph of ``doc`` (the node
    module's docstring), every parameter with its default and unit, the topics."""
    print('usage: ros2 run fst_ros predictor [--ros-args -p name:=value ...'
          ' --params-file FILE -r topic:=new_topic]\n')
    print(doc.strip().split('\n\n')[0])
    print('\nparameters (see msg_docs/parameters.md):')
    for row in node_parameters():
        unit = f' [{row.unit}]' if row.unit and row.unit != '-' else ''
        print(f'  {row.name} (default {row.default!r}){unit}: {row.description}')
    print('  track.* / vehicle.* (train.* with train_file): physical parameters '
          '(config/*_reference.yaml)')
    print('\ntopics: ' + ', '.join(f'{t.name} ({t.type}, {t.direction})' for t in TOPICS.values()))
    print('with train_file, for every wheelset j: ' + ', '.join(
        f'{t.name} ({t.type}, {t.direction})' for t in topics.WHEELSET_TOPICS.values()))
    print('with invert.enabled: ' + ', '.join(
        f'{t.name} ({t.type}, {t.direction})' for t in topics.INVERT_TOPICS.values()))


def one_line(exc):
    """The first line of an exception's message (rcl errors carry a backtrace after it)."""
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]

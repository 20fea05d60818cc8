"""The files of a run: its rosbag2 MCAP bag, track layout and fault list, and the collection.

A bag (:func:`write_run`, :class:`fst_ros.bag.BagWriter`) holds the topics the predictor
reads, named, typed and offered with the QoS of :mod:`fst_ros.msgs.topics`:

- ``/speed`` (``geometry_msgs/msg/TwistStamped``, frame ``track``): ``twist.linear.x`` = the
  measured speed along increasing chainage in m/s (negative towards decreasing chainage);
  every other field 0.
- ``/position`` (``geometry_msgs/msg/PointStamped``, frame ``track``): ``point.x`` = the
  measured chainage in m; y = z = 0.
- or, for the odometry variant, one ``/odom`` (``nav_msgs/msg/Odometry``, frame ``track``,
  child frame ``base_link``): ``pose.pose.position.x`` = chainage, ``twist.twist.linear.x`` =
  speed, identity orientation, the x variances in the covariance diagonals.

Messages are encoded by :mod:`fst_ros.msgs.cdr` with zero padding (:func:`encode_sample`),
because ``rclpy.serialization.serialize_message`` leaves the CDR alignment padding
uninitialised (it differs between processes).  No wall-clock time is used (the writer's
wall-time chunk flush is off, ros_distro is fixed), so the same command writes byte-identical
files.

:func:`make_bags` writes the bundled collection (:func:`fst_ros.sim.bundled.run_specs`): one
directory per run, each track layout in ``<out>/tracks/<run>.yaml`` (``sections: [{name,
start_m, end_m, joint_m}]``, read by :meth:`fst_ros.track.layout.TrackLayout.from_yaml`) and
the faults of a faulty run in ``<out>/tracks/<run>_faults.yaml``.  :func:`summary_line` is
a bag's bullet in bags/README.md.
"""
from __future__ import annotations

import textwrap
from pathlib import Path

import yaml

from fst_ros.bag import BagError, BagWriter, type_description_hash
from fst_ros.msgs import cdr
from fst_ros.msgs.topics import ODOMETRY_TYPE, POSITION_TYPE, SENSOR_QOS, SPEED_TYPE
from fst_ros.sim.bundled import run_specs
from fst_ros.sim.runs import simulate
from fst_ros.sim.sensors import CHILD_FRAME, ODOM_TOPIC, POSITION_TOPIC, SPEED_TOPIC

__all__ = ['GENERATOR', 'ROS_DISTRO', 'SLAB_LENGTH_M', 'TOPIC_TYPES', 'encode_sample',
           'faults_yaml', 'layout_yaml', 'make_bags', 'summary_line', 'write_run']

#: the generator named in every bundled bag (metadata custom_data, also stored in the .mcap)
#: and in the layout and fault files.  Changing it changes every bundled file, so the bags
#: must then be regenerated (``fst-make-bags --out bags``) and committed with it.
GENERATOR = 'fst-make-bags (fst_ros.sim)'
#: slab length of the bundled layouts, m (documented in the layout files)
SLAB_LENGTH_M = 6.0
ROS_DISTRO = 'jazzy'
#: message type of each topic, in bag order
TOPIC_TYPES = {SPEED_TOPIC: SPEED_TYPE, POSITION_TOPIC: POSITION_TYPE,
               ODOM_TOPIC: ODOMETRY_TYPE}
#: files a bag directory may hold when make_bags replaces it
_BAG_FILES = ('metadata.yaml', 'metadata.yaml.tmp')


def _variance(value):
    """Return a 6x6 covariance (36 values, row-major) with ``value`` for x and 0 elsewhere."""
    return (float(value),) + (0.0,) * 35


def encode_sample(sample, speed_var=0.0, position_var=0.0):
    """Return the CDR bytes of a sample's message (zero padding, as rclpy decodes them).

    Parameters
    ----------
    sample : fst_ros.sim.sensors.Sample
        Its topic chooses the message type (:data:`TOPIC_TYPES`).
    speed_var : float
        /odom twist covariance of linear x, m^2/s^2.
    position_var : float
        /odom pose covariance of position x, m^2.

    Returns
    -------
    bytes
    """
    stamp, frame = sample.stamp_ns, sample.frame_id
    if sample.topic == SPEED_TOPIC:
        return cdr.twist_stamped(stamp, frame, (sample.speed_mps, 0.0, 0.0))
    if sample.topic == POSITION_TOPIC:
        return cdr.point_stamped(stamp, frame, (sample.chainage_m, 0.0, 0.0))
    if sample.topic == ODOM_TOPIC:
        return cdr.odometry(stamp, frame, CHILD_FRAME, (sample.chainage_m, 0.0, 0.0),
                            (sample.speed_mps, 0.0, 0.0),
                            pose_covariance=_variance(position_var),
                            twist_covariance=_variance(speed_var))
    raise BagError(f'no encoder for topic {sample.topic!r}')


def _prepare_bag_dir(bag_dir):
    """Empty an existing bag directory (only metadata.yaml and .mcap files); returns nothing."""
    bag = Path(bag_dir)
    if not bag.exists():
        return
    if not bag.is_dir():
        raise BagError(f'{bag}: exists and is not a directory')
    files = list(bag.iterdir())
    foreign = [p.name for p in files if not (p.is_file() and (p.name in _BAG_FILES
                                                               or p.suffix == '.mcap'))]
    if foreign:
        raise BagError(f'{bag}: not a bag directory (holds {", ".join(sorted(foreign))}), '
                       'not overwriting')
    for p in files:
        p.unlink()


def write_run(bag_dir, samples, *, speed_var=0.0, position_var=0.0, custom_data=None,
              progress=False, desc=None):
    """Write samples as a rosbag2 MCAP bag, deterministically (no wall-clock time).

    Parameters
    ----------
    bag_dir : str or Path
        The bag directory; an existing bag there is replaced, anything else refused
        (:class:`fst_ros.bag.BagError`).
    samples : iterable of fst_ros.sim.sensors.Sample
        In log-time order; log time and publish time (= stamp) are the samples'.
    speed_var, position_var : float
        The /odom covariances, see :func:`encode_sample` (m^2/s^2, m^2).
    custom_data : dict of str to str, optional
        metadata.yaml ``custom_data``.
    progress : bool
        Show a tqdm progress bar titled ``desc`` (default: the directory name).
    desc : str, optional

    Returns
    -------
    dict of str to int
        {topic: messages written}.
    """
    samples = list(samples)
    topics = [t for t in TOPIC_TYPES if any(s.topic == t for s in samples)]
    _prepare_bag_dir(bag_dir)
    counts = dict.fromkeys(topics, 0)
    writer = BagWriter(bag_dir, flush_period_s=None, ros_distro=ROS_DISTRO,
                       custom_data=custom_data)
    with writer:
        for topic in topics:
            type_name = TOPIC_TYPES[topic]
            writer.add_topic(topic, type_name, [SENSOR_QOS], type_description_hash(type_name))
        iterator = samples
        if progress:
            from tqdm import tqdm
            iterator = tqdm(samples, desc=desc or Path(bag_dir).name, unit='msg', leave=False)
        for s in iterator:
            writer.write(s.topic, encode_sample(s, speed_var, position_var), s.log_ns,
                         s.stamp_ns)
            counts[s.topic] += 1
    return counts


def _yaml_text(comment, doc):
    """Return ``comment`` lines as ``# `` comments followed by ``doc`` as block YAML."""
    head = ''.join(f'# {line}\n' for line in comment)
    return head + yaml.safe_dump(doc, sort_keys=False, default_flow_style=False)


def layout_yaml(spec):
    """Return the track layout YAML text of a run (floating-slab sections, chainage in m).

    Parameters
    ----------
    spec : fst_ros.sim.runs.RunSpec

    Returns
    -------
    str
        ``sections: [{name, start_m, end_m, joint_m}]``, the predictor's ``layout_file``.
    """
    sections = [{'name': s.name, 'start_m': float(s.start_m), 'end_m': float(s.end_m),
                 'joint_m': float(s.joint_m)} for s in spec.sections]
    return _yaml_text(
        [f'Track layout of the bag {spec.name} (written by {GENERATOR}).',
         f'Floating-slab sections, chainage in m; slab length {SLAB_LENGTH_M:g} m; joint_m = '
         'chainage of one slab joint.'],
        {'sections': sections})


def faults_yaml(record):
    """Return the YAML text listing a run's injected faults.

    Parameters
    ----------
    record : fst_ros.sim.runs.RunRecord

    Returns
    -------
    str
        ``run``, ``start_ns`` and ``faults: [{kind, topic, t_s, stamp_ns, value, note}]``
        (:meth:`fst_ros.sim.faults.Fault.as_dict`; times in s and int ns).
    """
    return _yaml_text(
        [f'Faults injected into the bag {record.spec.name} ({GENERATOR}).',
         't_s: seconds after start_ns of the sample hit (gap: its start); value: nan -,',
         'absurd_speed m/s, position_jump m (kept to the end), gap length s,',
         'out_of_order delivery delay s; note: the wrong frame_id.'],
        {'run': record.spec.name, 'start_ns': record.start_ns,
         'faults': [f.as_dict() for f in record.faults]})


def _rate_text(hz):
    """Return a rate as '20 Hz'."""
    return f'{hz:g} Hz'


def _fault_label(fault):
    """Return a short description of a fault's kind, topic and size (for the README)."""
    kind, value = fault.kind, fault.value
    text = {'nan': 'NaN', 'absurd_speed': f'speed {value:g} m/s',
            'wrong_frame': f"frame_id '{fault.note}'", 'position_jump': f'{value:+g} m jump',
            'out_of_order': 'out-of-order stamp', 'gap': f'{value:g} s gap'}[kind]
    return f'{text} on {fault.topic}' if fault.topic != '*' else f'{text} on every topic'


def summary_line(record):
    """Return the bags/README.md bullet (wrapped at 99 columns) describing one bag.

    Parameters
    ----------
    record : fst_ros.sim.runs.RunRecord

    Returns
    -------
    str
    """
    spec, prof = record.spec, record.spec.profile
    parts = [f'`{spec.name}/`: {spec.description}; {record.duration_s:.1f} s, chainage '
             f'{prof.x0_m:.0f} to {prof.end_x_m:.0f} m ({prof.distance_m:.0f} m), max '
             f'{prof.max_speed_mps * 3.6:.1f} km/h, |a| <= {prof.max_accel_mps2:.2f} m/s^2, '
             f'jerk <= {prof.max_jerk_mps3:.2f} m/s^3']
    if spec.odometry:
        parts.append(f'`/odom` Odometry {_rate_text(spec.position.rate_hz)} '
                     f'({record.counts[ODOM_TOPIC]} msgs)')
    else:
        parts.append(f'`/speed` TwistStamped {_rate_text(spec.speed.rate_hz)} '
                     f'({record.counts[SPEED_TOPIC]} msgs), `/position` PointStamped '
                     f'{_rate_text(spec.position.rate_hz)} ({record.counts[POSITION_TOPIC]} '
                     'msgs)')
    drops = sum(len(v) for v in record.dropped.values())
    parts.append(f'{sum(record.counts.values())} messages, {drops} single dropouts')
    slabs = ', '.join(f'{s.name} {s.start_m:.0f}-{s.end_m:.0f} m' for s in spec.sections)
    parts.append(f'floating slab {slabs} (`{spec.layout_file}`)')
    if record.faults:
        groups = {}
        for f in record.faults:
            groups.setdefault(_fault_label(f), []).append(f'{f.t_s:.2f}')
        listed = '; '.join(f'{label} at {", ".join(times)} s' for label, times in groups.items())
        parts.append(f'faults (`{spec.faults_file}`): {listed}')
    text = '- ' + '; '.join(parts) + '.'
    return textwrap.fill(text, width=99, subsequent_indent='  ', break_on_hyphens=False,
                         break_long_words=False)


def make_bags(out_dir='bags', only=None, progress=False):
    """Write the bundled bags, track layouts and faults.

    Parameters
    ----------
    out_dir : str or Path
        The collection directory (created); track layouts and faults go to
        ``<out_dir>/tracks/``.
    only : sequence of str, optional
        Names of the runs to write (default: all of :func:`fst_ros.sim.bundled.run_specs`);
        an unknown name raises ValueError.
    progress : bool
        Show a progress bar per bag.

    Returns
    -------
    dict of str to fst_ros.sim.runs.RunRecord
        {name: record} of the runs written.
    """
    specs = run_specs()
    names = list(specs) if not only else list(only)
    unknown = sorted(set(names) - set(specs))
    if unknown:
        raise ValueError(f'unknown runs {unknown} (known: {", ".join(specs)})')
    out = Path(out_dir)
    (out / 'tracks').mkdir(parents=True, exist_ok=True)
    records = {}
    for name in names:
        spec = specs[name]
        record = simulate(spec)
        custom = {'generator': GENERATOR, 'run': name, 'seed': str(spec.seed),
                  'layout': spec.layout_file}
        counts = write_run(out / name, record.samples, speed_var=spec.speed.noise_mps ** 2,
                           position_var=spec.position.noise_m ** 2, custom_data=custom,
                           progress=progress, desc=name)
        if counts != record.counts:
            raise BagError(f'{name}: wrote {counts}, simulated {record.counts}')
        (out / spec.layout_file).write_text(layout_yaml(spec))
        if spec.faults:
            (out / spec.faults_file).write_text(faults_yaml(record))
        records[name] = record
    return records

"""The predictor node's parameters: one table (name, default, unit, description, range).

Defaults come from ``config/predictor.yaml`` (a ROS 2 parameters file) and the track/vehicle
YAML files; this module holds the descriptions and ranges, and is the source for the node's
parameter descriptors and for the msg_docs consistency test. No rclpy import.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from fst_ros.paramset import ParameterError, config_path, read_yaml
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.params import TrainParams, VehicleParams, load_track_vehicle

NODE_NAME = 'fst_predictor'


#: node parameters that can be changed at run time (``ros2 param set``), range-checked; every
#: other parameter is read-only once the node is configured
RUNTIME_PARAMETERS = ('quasi_steady_tol', 'stale_timeout_s', 'max_position_jump_m',
                      'diagnostics_period_s')


@dataclass(frozen=True)
class NodeParam:
    """A node parameter: name, default (typed), unit, description, numeric range or choices."""

    name: str
    default: object
    unit: str
    description: str
    lower: float | None = None
    upper: float | None = None
    choices: tuple = ()

    @property
    def read_only(self):
        """False for the :data:`RUNTIME_PARAMETERS`, True for every other one."""
        return self.name not in RUNTIME_PARAMETERS


_SPEC = [
    ('track_file', '', 'track parameter YAML; empty = config/track_reference.yaml'),
    ('vehicle_file', '', 'vehicle parameter YAML; empty = config/vehicle_reference.yaml'),
    ('train_file', '', 'train parameter YAML (train: section); empty = no train, the half '
     'vehicle of vehicle_file'),
    ('position_reference', '', 'what the position input locates: leading_wheelset = the '
     'chainage of wheelset 1, car_centre = the centre of car 1', None, None,
     ('leading_wheelset', 'car_centre')),
    ('layout_file', '', 'floating-slab sections YAML; empty = floating slab everywhere'),
    ('joint_chainage_m', 'm', 'chainage of one slab joint (used without a layout file)',
     -1e9, 1e9),
    ('track_frame', '', 'frame_id of inputs and outputs (x along chainage, z up, REP 103)'),
    ('input_mode', '', 'separate: speed + position topics; odometry: one odom topic',
     None, None, ('separate', 'odometry')),
    ('input_reliability', '', 'QoS reliability of the input subscriptions',
     None, None, ('best_effort', 'reliable')),
    ('table_file', '', 'harmonic table (.npz); empty = the cache ~/.cache/fst_ros/tables'),
    ('table_max_speed_kmh', 'km/h', 'highest table speed (when the table is built)', 1.0,
     720.0),
    ('table_step_kmh', 'km/h', 'table speed step (when the table is built)', 0.01, 50.0),
    ('table_harmonics', '-', 'harmonics S of the table; 0 = chosen for table_tolerance', 0, 64),
    ('table_tolerance', '-', 'contact-force truncation tolerance, fraction of (M1+M2) g',
     1e-9, 0.1),
    ('table_workers', '-', 'processes of the local pool that builds missing tables; 0 = all '
     'CPUs. On a Dask cluster: prebuild them with fst-precompute --scheduler ADDRESS (with '
     '--train, --roughness) into the cache, where the node finds them', 0, 256),
    ('speed_tol_mps', 'm/s', 're-solve the coupling when the speed moved more than this',
     0.0, 10.0),
    ('quasi_steady_tol', '-', 'flag predictions whose estimated quasi-steady error (fraction '
     'of (M1+M2) g) exceeds this while accelerating or braking; 0 = no check', 0.0, 1.0),
    ('stale_timeout_s', 's', 'an input older than this is reported stale', 0.001, 3600.0),
    ('reorder_timeout_s', 's', 'separate inputs: the longest a position waits for a speed '
     'stamped at or after it (so that the output does not depend on which topic arrived '
     'first); released after it with the speeds received so far and counted; 0 = no wait',
     0.0, 10.0),
    ('max_position_jump_m', 'm', 'abs(dx - v dt) above this is reported as a position jump',
     0.0, 1e6),
    ('diagnostics_period_s', 's', 'period of /diagnostics', 0.01, 3600.0),
    ('record_bag', '', 'directory of the MCAP bag recording inputs and outputs; empty = off'),
    ('hardware_id', '', 'hardware_id of every /diagnostics status (e.g. the train or vehicle '
     'number); empty = the node\'s fully qualified name'),
    ('autostart', '', 'configure and activate the lifecycle node at start; false = stay '
     'unconfigured until "ros2 lifecycle set <node> configure" (and activate)'),
    ('roughness.enabled', '', 'add the rail-roughness part where a layout section names a '
     'roughness_file; false = static + parametric (smooth rail) only'),
    ('roughness.table_file', '', 'roughness table (.npz); empty = the cache, built there when '
     'missing'),
    ('roughness.lambda_min_m', 'm', 'shortest roughness wavelength of the roughness table '
     '(when it is built)', 0.01, 10.0),
    ('roughness.lambda_max_m', 'm', 'longest roughness wavelength kept', 0.1, 1000.0),
    ('invert.enabled', '', 'publish the force of the loaded slabs on the tunnel invert '
     '(invert/slab_forces, invert/total_force); false = no invert topics'),
    ('invert.table_file', '', 'invert table (.npz) built for the harmonic table; empty = the '
     'cache, filled there as needed'),
    ('invert.build', '', 'when the invert table\'s speeds are computed: startup = every one at '
     'start-up (in parallel), lazy = each when a prediction first needs it, auto = startup in '
     'the node, lazy in the offline replay', None, None, ('auto', 'startup', 'lazy')),
]


def node_defaults():
    """Default values of the node parameters: config/predictor.yaml, read as every ROS 2
    parameters file is (:func:`read_params_file`)."""
    return read_params_file(config_path('predictor.yaml'))


def node_parameters():
    """The node's own parameters as :class:`NodeParam` rows, defaults from the config file."""
    defaults = node_defaults()
    rows = []
    for spec in _SPEC:
        name, unit, desc = spec[0], spec[1], spec[2]
        lower, upper, choices = (list(spec[3:]) + [None, None, ()])[:3]
        if name not in defaults:
            raise ParameterError(f'config/predictor.yaml has no default for {name!r}')
        value = defaults[name]
        if lower is not None:          # numeric: int stays int, anything else is a float
            value = value if isinstance(value, int) and isinstance(lower, int) else \
                float(value)
        rows.append(NodeParam(name, value, unit, desc, lower, upper, tuple(choices or ())))
    extra = set(defaults) - {r.name for r in rows}
    if extra:
        raise ParameterError(f'config/predictor.yaml: unknown parameter(s) {sorted(extra)}')
    return rows


#: upper bounds of the track.* / vehicle.* / train.* parameters (their ROS descriptors'
#: floating_point_range, checked by the validator too): generous, physically sensible limits
#: (about 100 times the reference values); the lower bounds are the parameter classes' own
PHYSICAL_UPPER = {
    'track.EI1': 1e10, 'track.m1': 1e4, 'track.k1': 1e11, 'track.c1': 1e9, 'track.EI2': 1e12,
    'track.m2': 1e6, 'track.k2': 1e11, 'track.c2': 1e9, 'track.L': 100.0,
    'vehicle.M1': 1e6, 'vehicle.M2': 1e6, 'vehicle.ku': 1e10, 'vehicle.zeta': 10.0,
    'vehicle.kH': 1e12, 'vehicle.g': 100.0,
    'train.body_mass': 1e7, 'train.body_pitch_inertia': 1e10, 'train.bogie_mass': 1e6,
    'train.bogie_pitch_inertia': 1e8, 'train.wheelset_mass': 1e6,
    'train.primary_stiffness': 1e10, 'train.primary_damping': 1e8,
    'train.secondary_stiffness': 1e10, 'train.secondary_damping': 1e8,
    'train.bogie_half_distance': 100.0, 'train.axle_half_distance': 100.0, 'train.kH': 1e12,
    'train.g': 100.0, 'train.n_cars': 64, 'train.car_length': 1000.0,
}


def physical_bounds(name):
    """(lower, upper) of physical parameter ``name`` (``track.EI1``, ...); None: not numeric
    (``track.slab_joints``). An integer parameter (``train.n_cars``) has integer bounds."""
    prefix, field = name.split('.', 1)
    kind = {'track': TrackParams, 'vehicle': VehicleParams, 'train': TrainParams}[prefix]
    for fname, _unit, _doc, lower, _upper, _optional in kind.describe():
        if fname == field and name in PHYSICAL_UPPER:
            upper = PHYSICAL_UPPER[name]
            if isinstance(upper, int):
                return int(lower), upper
            return float(lower or 0.0), float(upper)
    return None


def physical_parameters(track, vehicle):
    """track.* and vehicle.* (or, for a TrainParams ``vehicle``, train.*) rows (name, value,
    unit, description) for ROS parameters."""
    rows = []
    for prefix, params in (('track', track), (_prefix(vehicle), vehicle)):
        for name, unit, doc, _lo, _hi, optional in type(params).describe():
            value = getattr(params, name)
            if optional and value is None:
                value = 0.0            # ROS parameters have no None: 0 = feature off
                doc = f'{doc}; 0 = unset'
            rows.append((f'{prefix}.{name}', value, unit, doc))
    return rows


def _prefix(vehicle):
    """'train' for a TrainParams, 'vehicle' for the half vehicle."""
    return 'train' if isinstance(vehicle, TrainParams) else 'vehicle'


def _split_physical(values):
    """({field: value} of track.*, of vehicle.* or train.*) from ROS parameter values (kH 0 =
    unset)."""
    tr, ve = {}, {}
    for key, value in values.items():
        prefix, name = key.split('.', 1)
        (tr if prefix == 'track' else ve)[name] = value
    if ve.get('kH') == 0.0 or (isinstance(ve.get('kH'), float) and math.isnan(ve['kH'])):
        ve['kH'] = None
    return tr, ve


def apply_overrides(track, vehicle, values):
    """Track/vehicle (or train) with ``{'track.EI1': ..., 'vehicle.kH': ...}`` (or
    ``'train.n_cars'``) applied (validated)."""
    tr, ve = _split_physical(values)
    return track.replace(**tr) if tr else track, vehicle.replace(**ve) if ve else vehicle


# ---------------------------------------------------------------------------------------------
# where requested values come from: the node gets them from rclpy (its overrides: -p and
# params files merged by rcl); the replay and the defaults read parameters files here


def node_fqn(namespace='/', name=NODE_NAME):
    """The fully qualified node name (``/train1/fst_predictor``) of the node started with
    ``-r __ns:=namespace``; ParameterError for a namespace rcl would refuse."""
    ns = str(namespace)
    if not ns.startswith('/'):
        raise ParameterError(f'namespace {ns!r} must be absolute (start with "/")')
    parts = [p for p in ns.split('/')[1:]]
    if ns != '/' and not all(_SEGMENT.fullmatch(p) and not p[0].isdigit() for p in parts):
        raise ParameterError(f'namespace {ns!r}: each part must be letters, digits or "_" '
                             f'(not starting with a digit), "/"-separated, no trailing "/"')
    return f'{ns.rstrip("/")}/{name}'


_SEGMENT = re.compile(r'\w+')


def params_file_sections(path):
    """The node sections of a ROS 2 parameters file as rcl reads them: a list of (node name
    key, ros__parameters mapping) in file order. Nested keys are joined with "/"
    (``/train1: {fst_predictor: {ros__parameters: ...}}`` is ``/train1/fst_predictor``) and a
    key without a leading "/" gets one (``fst_predictor`` is ``/fst_predictor``: the node in
    the root namespace only). ParameterError for what rcl refuses to parse."""
    doc = read_yaml(path, 'parameters file')
    if not isinstance(doc, dict):
        raise ParameterError(f'{path}: expected "/**/{NODE_NAME}: ros__parameters: ..." '
                             f'mappings')
    sections = []

    def walk(mapping, prefix):
        for key, value in mapping.items():
            name = f'{prefix}/{key}' if prefix else str(key)
            if not isinstance(value, dict):
                raise ParameterError(f'{path}: {name}: expected a "ros__parameters:" mapping')
            if '//' in name or name.endswith('/'):
                raise ParameterError(f'{path}: {name}: repeated or trailing "/" in the node '
                                     f'name')
            for part in name.lstrip('/').split('/'):
                if part not in ('*', '**') and not _SEGMENT.fullmatch(part):
                    raise ParameterError(f'{path}: {name}: a node name or namespace part '
                                         f'must be letters, digits, "_", or exactly * or **')
            if 'ros__parameters' in value:
                params = value['ros__parameters']
                if not isinstance(params, dict):
                    raise ParameterError(f'{path}: {name}: expected a "ros__parameters:" '
                                         f'mapping')
                sections.append((name if name.startswith('/') else f'/{name}', params))
                rest = {k: v for k, v in value.items() if k != 'ros__parameters'}
                walk(rest, name)
            else:
                walk(value, name)
    walk(doc, '')
    return sections


def key_matches(key, fqn):
    """True if the node name key of a parameters file (absolute, see
    :func:`params_file_sections`) applies to the node ``fqn``, as rcl matches it: a ``*``
    part stands for exactly one name part, a ``**`` part for any number (zero included), so
    ``/**`` applies to every node and ``/**/fst_predictor`` to fst_predictor in any
    namespace."""
    pattern = ''
    for part in key.split('/')[1:]:
        pattern += {'**': r'(/\w+)*', '*': r'(/\w+)'}.get(part, '/' + re.escape(part))
    return re.fullmatch(pattern, fqn) is not None


def read_params_file(path, namespace='/'):
    """The parameters of fst_predictor in ``namespace`` from a ROS 2 parameters file, merged
    as rcl merges them: every section whose node name key matches (:func:`key_matches`),
    in file order, a later section overriding an earlier one; ParameterError if unreadable.

    Not ``rclpy.parameter.parameter_dict_from_yaml_file``: it knows ``/**`` only (not
    ``/**/name``, ``*`` or nested namespaces), raises for a file that has only a ``/**``
    section, and returns Parameter messages to convert back.
    """
    fqn = node_fqn(namespace)
    values = {}
    for key, params in params_file_sections(path):
        if key_matches(key, fqn):
            values.update(_flatten(params))
    return values


def _flatten(params, prefix=''):
    """Nested ROS parameter mappings as dotted names (track: {EI1: ..} -> track.EI1)."""
    out = {}
    for key, value in params.items():
        if isinstance(value, dict):
            out.update(_flatten(value, f'{prefix}{key}.'))
        else:
            out[f'{prefix}{key}'] = value
    return out


def resolve_parameters(overrides=None, params_file=None, namespace='/'):
    """Validated node parameter values (dict): config/predictor.yaml, then a params file (the
    sections that apply to fst_predictor in ``namespace``, as for the node started with
    ``-r __ns:=namespace``), then overrides, through the node's own validator
    (:func:`validate_parameters`); ParameterError on bad input."""
    requested = read_params_file(params_file, namespace) if params_file else {}
    requested.update(overrides or {})
    if requested.get('record_bag'):
        raise ParameterError('record_bag is a parameter of the live node; fst-replay writes '
                             'its output bag to --out')
    return validate_parameters(requested)


# ---------------------------------------------------------------------------------------------
# validation: the one code path of the node and the replay

#: parameters that rclpy itself declares on every node (left to rclpy, never "unknown")
RCLPY_PARAMETERS = ('use_sim_time', 'start_type_description_service')
#: the QoS policies of the input subscriptions that ``qos_overrides.<topic>.subscription.*``
#: may set (rclpy's QoSOverridingOptions.with_default_policies) and the values allowed
QOS_OVERRIDE_POLICIES = {'reliability': ('best_effort', 'reliable', 'system_default',
                                         'best_available'),
                         'history': ('keep_last', 'keep_all', 'system_default'),
                         'depth': None}
#: the input topics (resolved, default namespace and no remapping) of each input_mode
INPUT_TOPICS = {'separate': ('/speed', '/position'), 'odometry': ('/odom',)}


def qos_override_names(input_topics):
    """The ``qos_overrides.*`` parameter names the node accepts for these resolved input
    topic names (every other ``qos_overrides.*`` name is refused as unknown)."""
    return [f'qos_overrides.{t}.subscription.{p}' for t in input_topics
            for p in QOS_OVERRIDE_POLICIES]


def _check_qos_overrides(requested, input_topics):
    """ParameterError for a qos_overrides.* value the input subscriptions cannot take."""
    for name in qos_override_names(input_topics):
        if name not in requested:
            continue
        value, allowed = requested[name], QOS_OVERRIDE_POLICIES[name.rsplit('.', 1)[1]]
        if allowed is None:
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 10000:
                raise ParameterError(f'parameter {name} must be an integer in [1, 10000], got '
                                     f'{value!r}')
        elif value not in allowed:
            raise ParameterError(f'parameter {name} must be one of {", ".join(allowed)}, got '
                                 f'{value!r}')


def _typed(row, value):
    """The value of a node parameter converted to its row's type, or ParameterError."""
    where = f'parameter {row.name}'
    if isinstance(row.default, bool):                       # bool: true or false only
        if not isinstance(value, bool):
            raise ParameterError(f'{where} must be true or false, got {value!r}')
        return value
    if row.lower is None:                                   # text
        if not isinstance(value, str):
            raise ParameterError(f'{where} must be a string, got {value!r}')
        if row.choices and value not in row.choices:
            raise ParameterError(f'{where} must be one of {", ".join(row.choices)}, got '
                                 f'{value!r}')
        return value
    unit = f' {row.unit}' if row.unit not in ('', '-') else ''
    if isinstance(row.lower, int) and isinstance(row.upper, int):    # integer
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(f'{where} must be an integer, got {value!r}')
    else:                                                   # double: integer literals too
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f'{where} must be a number{unit and " in" + unit}, got '
                                 f'{value!r}')
        value = float(value)
        if not math.isfinite(value):
            raise ParameterError(f'{where} must be finite, got {value}')
    if not row.lower <= value <= row.upper:
        raise ParameterError(f'{where} must be in [{row.lower:g}, {row.upper:g}]{unit}, got '
                             f'{value:g}')
    return value


def typed_value(row, value):
    """``value`` of node parameter ``row`` (a :class:`NodeParam`) checked and converted to its
    type (an integer literal for a double too); ParameterError (one line) if invalid."""
    return _typed(row, value)


def _unknown(names, known):
    """ParameterError for the first unknown name, with the closest known one as a hint."""
    import difflib
    for name in sorted(names):
        if name in known or name in RCLPY_PARAMETERS:
            continue
        close = difflib.get_close_matches(name, known, n=1)
        hint = f' (did you mean {close[0]}?)' if close else ''
        raise ParameterError(f'unknown parameter {name!r}{hint}; see --help or '
                             f'msg_docs/parameters.md')


def check_output_directory(path, what):
    """Raise ParameterError unless ``path`` can become a new bag directory.

    rosbag2's rule: the directory must not exist yet, or be empty. The directory is created
    (with its parents) so that a read-only or impossible location fails now, with one line,
    rather than after the table has been built.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ParameterError(f'{what} {path}: exists and is not a directory')
    if path.is_dir() and any(path.iterdir()):
        raise ParameterError(f'{what} {path}: exists and is not empty (a bag is never '
                             f'overwritten; choose a new directory)')
    from fst_ros.outputs import out_dir
    try:
        out_dir(path)
    except ParameterError as exc:
        raise ParameterError(f'{what} {exc}') from None


def validate_parameters(requested, *, create_dirs=True, input_topics=None):
    """Every parameter of the node, validated and typed, from the requested overrides.

    Parameters
    ----------
    requested : dict
        Parameter name -> value as given by the user (``--ros-args -p``, a params file, or
        ``fst-replay -p``); values as YAML parses them, so an integer literal is accepted for
        a double parameter. Names that rclpy declares itself (``use_sim_time``, ...) are left
        to rclpy.
    create_dirs : bool
        Check (and create) the ``record_bag`` directory.
    input_topics : dict, optional
        ``input_mode`` -> resolved names of its input topics (the node passes its own,
        namespace and remapping applied); default :data:`INPUT_TOPICS`. Only
        ``qos_overrides.<input topic>.subscription.{reliability,history,depth}`` are accepted.

    Returns
    -------
    dict
        Every node parameter (config/predictor.yaml defaults, then ``requested``) and every
        ``track.*`` / ``vehicle.*`` parameter (the values of ``track_file`` /
        ``vehicle_file``, then ``requested``), each of its declared type; with a
        ``train_file``, ``train.*`` (that file's values, then ``requested``) instead of
        ``vehicle.*``.

    Raises
    ------
    ParameterError
        One line naming the parameter: unknown name, wrong type, out of range, not one of
        the choices, an unreadable track/vehicle file, an unusable ``record_bag``.
    """
    rows = node_parameters()
    node = {r.name: r for r in rows}
    physical = {name for name, *_ in physical_parameters(TrackParams.reference(),
                                                         VehicleParams.reference())}
    physical |= {name for name, *_ in physical_parameters(TrackParams.reference(),
                                                          TrainParams.reference())}
    values = {r.name: _typed(r, requested[r.name]) for r in rows if r.name in requested
              and r.name == 'input_mode'}
    mode = values.get('input_mode', node['input_mode'].default)
    inputs = (input_topics or INPUT_TOPICS)[mode]
    _unknown(requested, sorted(set(node) | physical | set(qos_override_names(inputs))))
    values = {r.name: _typed(r, requested.get(r.name, r.default)) for r in rows}
    _check_qos_overrides(requested, inputs)
    track, vehicle = load_track_vehicle(values['track_file'], values['vehicle_file'])
    if values['train_file']:
        try:
            vehicle = TrainParams.from_yaml(values['train_file'])
        except ParameterError as exc:
            raise ParameterError(f'train_file {exc}') from None
    _check_vehicle_kind(requested, vehicle)
    known = {name for name, *_ in physical_parameters(track, vehicle)}
    phys = {k: v for k, v in requested.items() if k in known}
    for key, value in phys.items():           # one at a time: the error names the parameter
        if isinstance(value, bool):
            raise ParameterError(f'parameter {key} must be a number, got {value!r}')
        try:
            apply_overrides(track, vehicle, {key: value})
        except ParameterError as exc:
            owner = type(track if key.startswith('track.') else vehicle).__name__
            msg = str(exc).removeprefix(f'{owner}.{key.split(".", 1)[1]} ')
            if key.startswith('train.') and msg == str(exc):     # a check across fields
                msg = f'gives an invalid train: {msg.removeprefix(f"{owner}: ")}'
            raise ParameterError(f'parameter {key} {msg}') from None
    try:
        track, vehicle = apply_overrides(track, vehicle, phys)
    except ParameterError as exc:              # valid one by one, not together
        raise ParameterError(f'parameters {", ".join(sorted(phys))}: {exc}') from None
    rows = physical_parameters(track, vehicle)
    for name, value, unit, _d in rows:
        bounds = physical_bounds(name)
        if bounds is not None and not bounds[0] <= value <= bounds[1]:
            raise ParameterError(f'parameter {name} must be in [{bounds[0]:g}, {bounds[1]:g}] '
                                 f'{unit}, got {value:g}')
    values.update({name: value for name, value, _u, _d in rows})
    if values['record_bag'] and create_dirs:
        check_output_directory(values['record_bag'], 'record_bag')
    return values


def _check_vehicle_kind(requested, vehicle):
    """Refuse vehicle.* overrides with a train and train.* ones without (they would be
    silently ignored)."""
    train = isinstance(vehicle, TrainParams)
    wrong = sorted(k for k in requested if k.startswith('vehicle.' if train else 'train.'))
    if wrong and train:
        raise ParameterError(f'parameter {wrong[0]} applies to the half vehicle (train_file '
                             f'empty); with train_file set, use the train.* parameters')
    if wrong:
        raise ParameterError(f'parameter {wrong[0]} needs a train: set train_file (e.g. '
                             f'config/train_reference.yaml)')


def physical(values):
    """(TrackParams, VehicleParams or TrainParams) of validated parameter values (see
    validate_parameters, which holds every track.* and vehicle.* field, or train.* with a
    train_file: no file is read again)."""
    train = any(k.startswith('train.') for k in values)
    prefix = 'train' if train else 'vehicle'
    tr, ve = _split_physical({k: v for k, v in values.items()
                              if k.startswith(('track.', f'{prefix}.'))})
    kind = TrainParams if train else VehicleParams
    return (TrackParams.from_dict(tr, source='track.* parameters'),
            kind.from_dict(ve, source=f'{prefix}.* parameters'))


def is_train(vehicle):
    """True for a train (TrainParams), False for the half vehicle."""
    return isinstance(vehicle, TrainParams)


def _table_kind(path):
    """The ``kind`` recorded in a table file's header ('' if none or unreadable: the loader
    says why)."""
    import json
    import numpy as np
    try:
        with np.load(path, allow_pickle=False) as z:
            return json.loads(str(z['header'])).get('kind', '')
    except Exception:             # noqa: BLE001 - any failure is reported by the loader
        return ''


def load_table(params, track, vehicle, *, log=print, warn=print, progress=None):
    """(HarmonicTable, path) for the node parameters; (TrainTable, path) for a train.

    Policy (msg_docs/parameters.md): an explicit ``table_file`` is used as it is or refused
    (ParameterError: missing, unreadable, corrupt, or built for other parameters), and never
    written; the ``table_max_speed_kmh`` / ``table_step_kmh`` / ``table_harmonics`` /
    ``table_tolerance`` settings only describe tables that fst_ros builds. Without
    ``table_file`` the table comes from the cache (``$FST_ROS_CACHE`` or
    ``~/.cache/fst_ros/tables``) and is built there when missing or unusable.
    """
    from fst_ros.vehicle.cache import get_or_build
    from fst_ros.vehicle.table import HarmonicTable, TableError, speed_grid
    from fst_ros.vehicle.train_table import KIND, TrainTable, get_or_build_train_table
    train = is_train(vehicle)
    if params.get('table_file'):
        path = params['table_file']
        try:
            if train:
                table = TrainTable.load(path, track=track, vehicle=vehicle)
            elif _table_kind(path) == KIND:
                raise TableError(f'{path}: a train table, but train_file is empty (set '
                                 f'train_file to the train it was built for, or use a '
                                 f'single-wheel table)')
            else:
                table = HarmonicTable.load(path, track=track, vehicle=vehicle)
        except TableError as exc:
            msg = str(exc).removeprefix(f'{path}: ').split('; rebuild')[0]
            how = (f'build it with fst-precompute --train {params["train_file"]} --out {path}'
                   if train else f'build it with fst-precompute --out {path}')
            raise ParameterError(f'table_file {path}: {msg}; {how}, or leave table_file '
                                 f'empty to use the cache') from None
        log(f'loaded {path}: {table.describe()}')
        return table, str(path)
    speeds = speed_grid(params['table_max_speed_kmh'] / 3.6, params['table_step_kmh'] / 3.6)
    build = get_or_build_train_table if train else get_or_build
    table, path = build(track, vehicle, speeds, S=params['table_harmonics'] or 'auto',
                        tol=params['table_tolerance'], workers=params['table_workers'] or None,
                        progress=progress, log=log)
    return table, str(path)


__all__ = ['INPUT_TOPICS', 'NODE_NAME', 'NodeParam', 'PHYSICAL_UPPER', 'QOS_OVERRIDE_POLICIES',
           'RCLPY_PARAMETERS', 'RUNTIME_PARAMETERS', 'TrackParams', 'TrainParams',
           'VehicleParams', 'apply_overrides', 'check_output_directory', 'is_train',
           'key_matches', 'load_table', 'node_defaults', 'node_fqn',
           'node_parameters', 'params_file_sections', 'physical', 'physical_bounds',
           'physical_parameters', 'qos_override_names', 'read_params_file',
           'resolve_parameters', 'typed_value', 'validate_parameters']

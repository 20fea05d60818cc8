"""The predictor node's parameters: one table (name, default, unit, description, range).

Defaults come from ``config/predictor.yaml`` (a ROS 2 parameters file) and the track/vehicle
YAML files; this module holds the descriptions and ranges, and is the source for the node's
parameter descriptors and for the msg_docs consistency test. No rclpy import.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import yaml

from fst_ros.paramset import ParameterError, config_path
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.params import VehicleParams, load_track_vehicle

NODE_NAME = 'fst_predictor'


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


_SPEC = [
    ('track_file', '', 'track parameter YAML; empty = config/track_reference.yaml'),
    ('vehicle_file', '', 'vehicle parameter YAML; empty = config/vehicle_reference.yaml'),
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
    ('table_workers', '-', 'processes used to build the table; 0 = all CPUs', 0, 256),
    ('speed_tol_mps', 'm/s', 're-solve the coupling when the speed moved more than this',
     0.0, 10.0),
    ('quasi_steady_tol', '-', 'flag predictions whose estimated quasi-steady error (fraction '
     'of (M1+M2) g) exceeds this while accelerating or braking; 0 = no check', 0.0, 1.0),
    ('stale_timeout_s', 's', 'an input older than this is reported stale', 0.001, 3600.0),
    ('max_position_jump_m', 'm', 'abs(dx - v dt) above this is reported as a position jump',
     0.0, 1e6),
    ('diagnostics_period_s', 's', 'period of /diagnostics', 0.01, 3600.0),
    ('record_bag', '', 'directory of the MCAP bag recording inputs and outputs; empty = off'),
]


def node_defaults():
    """Default values of the node parameters from config/predictor.yaml."""
    path = config_path('predictor.yaml')
    doc = yaml.safe_load(path.read_text())
    try:
        return doc[NODE_NAME]['ros__parameters']
    except (KeyError, TypeError):
        raise ParameterError(f'{path}: expected {NODE_NAME}: ros__parameters: ...') from None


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


def physical_parameters(track, vehicle):
    """track.* and vehicle.* rows (name, value, unit, description) for ROS parameters."""
    rows = []
    for prefix, params in (('track', track), ('vehicle', vehicle)):
        for name, unit, doc, _lo, _hi, optional in type(params).describe():
            value = getattr(params, name)
            if optional and value is None:
                value = 0.0            # ROS parameters have no None: 0 = feature off
                doc = f'{doc}; 0 = unset'
            rows.append((f'{prefix}.{name}', value, unit, doc))
    return rows


def apply_overrides(track, vehicle, values):
    """Track/vehicle with ``{'track.EI1': ..., 'vehicle.kH': ...}`` applied (validated)."""
    tr, ve = {}, {}
    for key, value in values.items():
        prefix, name = key.split('.', 1)
        (tr if prefix == 'track' else ve)[name] = value
    if ve.get('kH') == 0.0 or (isinstance(ve.get('kH'), float) and math.isnan(ve['kH'])):
        ve['kH'] = None
    return track.replace(**tr) if tr else track, vehicle.replace(**ve) if ve else vehicle


def physical_from_files(params):
    """(TrackParams, VehicleParams) from params['track_file'] / ['vehicle_file'] or the
    reference files."""
    return load_track_vehicle(params.get('track_file'), params.get('vehicle_file'))


def load_table(params, track, vehicle, *, log=print, warn=print, progress=None):
    """(HarmonicTable, path) for the node parameters: table_file if it matches the physical
    parameters, otherwise the cached table, built (and saved) when missing."""
    from fst_ros.vehicle.precompute import get_or_build
    from fst_ros.vehicle.table import HarmonicTable, speed_grid
    if params.get('table_file'):
        try:
            return (HarmonicTable.load(params['table_file'], track=track, vehicle=vehicle),
                    params['table_file'])
        except Exception as exc:  # noqa: BLE001 - reported, then rebuilt below
            warn(f'{exc}')
    speeds = speed_grid(params['table_max_speed_kmh'] / 3.6, params['table_step_kmh'] / 3.6)
    table, path = get_or_build(track, vehicle, speeds, S=params['table_harmonics'] or 'auto',
                               tol=params['table_tolerance'],
                               path=params.get('table_file') or None,
                               workers=params['table_workers'] or None, progress=progress,
                               log=log)
    return table, str(path)


__all__ = ['NODE_NAME', 'NodeParam', 'TrackParams', 'VehicleParams', 'apply_overrides',
           'load_table', 'node_defaults', 'node_parameters', 'physical_from_files',
           'physical_parameters']

"""Typed parameter sets: SI units in field metadata, YAML loading, validation, a stable hash.

Every physical parameter of fst_ros lives in one dataclass field declared with :func:`param`.
The YAML files in ``config/`` are the single source of the default values; the ROS node exposes
the same fields as ROS parameters, and precomputed tables store :meth:`ParamSet.digest`.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import sys
from pathlib import Path

import yaml


class ParameterError(ValueError):
    """A parameter value or a parameter file is invalid (the message says which and why)."""


def param(unit, doc, *, lower=None, lower_open=True, upper=None, optional=False, choices=None):
    """Declare a dataclass field with its SI unit, description and admissible range.

    Parameters
    ----------
    unit : str
        SI unit of the value, e.g. ``'N*m^2'``; ``'-'`` for dimensionless, ``''`` for text.
    doc : str
        One-line description (shown in ROS parameter descriptors and msg_docs).
    lower, upper : float, optional
        Bounds of the admissible range; ``lower_open`` makes the lower bound exclusive.
    optional : bool
        The value may be ``None`` (feature switched off).
    choices : tuple of str, optional
        Admissible values of a text parameter.
    """
    meta = dict(unit=unit, doc=doc, lower=lower, lower_open=lower_open, upper=upper,
                optional=optional, choices=choices)
    return dataclasses.field(metadata=meta)


class ParamSet:
    """Base class of the parameter dataclasses (mixin: subclasses are frozen dataclasses)."""

    #: top-level key of this set in a YAML file
    yaml_key = ''
    #: file in config/ holding the reference values
    reference_file = ''

    def __post_init__(self):
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, _check(type(self).__name__, f,
                                                    getattr(self, f.name)))

    # -- construction --------------------------------------------------------------------
    @classmethod
    def from_dict(cls, values, *, source='dict'):
        """Build from a mapping of field name to value; unknown or missing keys are errors."""
        if not isinstance(values, dict):
            raise ParameterError(f'{source}: {cls.yaml_key} must be a mapping, got '
                                 f'{type(values).__name__}')
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(values) - set(names))
        if unknown:
            raise ParameterError(f'{source}: unknown {cls.yaml_key} parameter(s) {unknown}; '
                                 f'known: {names}')
        missing = [n for n in names if n not in values and
                   not cls._field(n).metadata.get('optional')]
        if missing:
            raise ParameterError(f'{source}: missing {cls.yaml_key} parameter(s) {missing}')
        kwargs = {n: values.get(n) for n in names}
        try:
            return cls(**kwargs)
        except ParameterError as exc:
            raise ParameterError(f'{source}: {exc}') from None

    @classmethod
    def from_yaml(cls, path):
        """Load the ``yaml_key`` section of a YAML file."""
        path = Path(path)
        doc = read_yaml(path, 'parameters')
        if not isinstance(doc, dict) or cls.yaml_key not in doc:
            raise ParameterError(f'{path}: no top-level "{cls.yaml_key}:" section')
        return cls.from_dict(doc[cls.yaml_key], source=str(path))

    @classmethod
    def reference(cls):
        """The reference parameter set shipped in ``config/`` (see :func:`config_path`)."""
        return cls.from_yaml(config_path(cls.reference_file))

    def replace(self, **changes):
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # -- description ---------------------------------------------------------------------
    @classmethod
    def _field(cls, name):
        return {f.name: f for f in dataclasses.fields(cls)}[name]

    @classmethod
    def describe(cls):
        """Rows (name, unit, doc, lower, upper, optional) for documentation and ROS descriptors."""
        return [(f.name, f.metadata['unit'], f.metadata['doc'], f.metadata['lower'],
                 f.metadata['upper'], f.metadata['optional']) for f in dataclasses.fields(cls)]

    def to_dict(self):
        """Field values as plain Python types (floats, str, None)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def digest(self):
        """SHA-256 (hex) of the canonical JSON of the values: identifies tables built for them."""
        payload = json.dumps({type(self).__name__: self.to_dict()}, sort_keys=True,
                             separators=(',', ':'), default=repr)
        return hashlib.sha256(payload.encode()).hexdigest()


def _check(owner, f, value):
    meta = f.metadata
    name = f'{owner}.{f.name}'
    if value is None:
        if meta.get('optional'):
            return None
        raise ParameterError(f'{name} is required ({meta["doc"]}, {meta["unit"]})')
    if meta.get('choices'):
        if value not in meta['choices']:
            raise ParameterError(f'{name} must be one of {list(meta["choices"])}, got {value!r}')
        return value
    if isinstance(value, str):  # PyYAML (YAML 1.1) reads 10.0e6 as a string
        try:
            value = float(value)
        except ValueError:
            pass
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f'{name} must be a number in {meta["unit"]}, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(f'{name} must be finite, got {value}')
    lo, hi = meta.get('lower'), meta.get('upper')
    if lo is not None and (value < lo or (meta.get('lower_open') and value == lo)):
        op = '>' if meta.get('lower_open') else '>='
        raise ParameterError(f'{name} must be {op} {lo} {meta["unit"]}, got {value}')
    if hi is not None and value > hi:
        raise ParameterError(f'{name} must be <= {hi} {meta["unit"]}, got {value}')
    return value


def read_yaml(path, what):
    """The parsed YAML document at path; ParameterError naming ``what`` if unreadable."""
    try:
        return yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ParameterError(f'{path}: cannot read the {what}: {exc}') from None


def config_dirs():
    """Directories searched for fst_ros config files, in order of preference."""
    dirs = []
    env = os.environ.get('FST_ROS_CONFIG_DIR')
    if env:
        dirs.append(Path(env))
    try:  # installed ROS package (colcon / ament index)
        from ament_index_python.packages import get_package_share_directory
        dirs.append(Path(get_package_share_directory('fst_ros')) / 'config')
    except Exception:  # noqa: BLE001 - no ament index or package not installed there
        pass
    dirs.append(Path(__file__).resolve().parents[1] / 'config')   # source checkout
    dirs.append(Path(sys.prefix) / 'share' / 'fst_ros' / 'config')  # pip install data_files
    return dirs


def config_path(name):
    """Path of config file ``name`` (first hit of :func:`config_dirs`), or ParameterError."""
    for d in config_dirs():
        if (d / name).is_file():
            return d / name
    raise ParameterError(f'config file {name!r} not found in {[str(d) for d in config_dirs()]}')

"""Grids over track parameters and the designs (track parameter sets) they span.

A grid is given as one specification per swept parameter, ``NAME=v1,v2,...`` (the values
listed) or ``NAME=start:stop:n`` (``n >= 2`` values from start to stop inclusive, evenly
spaced), NAME one of :data:`PARAMETERS` (fields of :class:`~fst_ros.track.params.TrackParams`,
SI units). The designs are the Cartesian product of the swept values, the first parameter
given varying slowest, each the base track with those fields replaced (and validated again by
TrackParams).
"""
from __future__ import annotations

import itertools
import math

#: sweepable TrackParams fields: name -> (SI unit, what it is)
PARAMETERS = {
    'L': ('m', 'slab length'),
    'k2': ('N/m^2', 'slab bearing stiffness per metre of track'),
    'm2': ('kg/m', 'slab mass per metre'),
    'EI2': ('N*m^2', 'slab bending stiffness'),
    'k1': ('N/m^2', 'rail pad stiffness per metre of track'),
    'c2': ('N*s/m^2', 'slab bearing damping per metre of track'),
}
#: most designs a grid may span
MAX_DESIGNS = 10_000
#: most values of one ``start:stop:n`` range
MAX_RANGE = 1000


def _number(text, spec):
    try:
        return float(text)
    except ValueError:
        raise ValueError(f'--grid {spec}: {text.strip()!r} is not a number') from None


def parse_spec(spec):
    """(name, values) of one grid specification ``NAME=v1,v2,...`` or ``NAME=start:stop:n``.

    Parameters
    ----------
    spec : str
        The specification; values in the SI unit of the parameter (:data:`PARAMETERS`).

    Returns
    -------
    name : str
    values : tuple of float
        In the order given (a range: ascending from start to stop, or descending).

    Raises
    ------
    ValueError
        One line naming the problem: no ``=``, an unknown name, a value that is not a number,
        not finite or not > 0, a value given twice, a range with n < 2 or n > MAX_RANGE.
    """
    spec = str(spec).strip()
    name, sep, body = spec.partition('=')
    name = name.strip()
    if not sep or not name or not body.strip():
        raise ValueError(f'--grid {spec}: expected NAME=v1,v2,... or NAME=start:stop:n')
    if name not in PARAMETERS:
        raise ValueError(f'--grid {spec}: unknown parameter {name!r} (known: '
                         f'{", ".join(PARAMETERS)})')
    unit = PARAMETERS[name][0]
    if ':' in body:
        parts = body.split(':')
        if len(parts) != 3:
            raise ValueError(f'--grid {spec}: a range is start:stop:n')
        start, stop = _number(parts[0], spec), _number(parts[1], spec)
        try:
            n = int(parts[2])
        except ValueError:
            raise ValueError(f'--grid {spec}: n of start:stop:n must be an integer, got '
                             f'{parts[2].strip()!r}') from None
        if not 2 <= n <= MAX_RANGE:
            raise ValueError(f'--grid {spec}: n of start:stop:n must be in 2..{MAX_RANGE}, '
                             f'got {n}')
        values = [start + (stop - start) * i / (n - 1) for i in range(n)]
        values[-1] = stop
    else:
        values = [_number(v, spec) for v in body.split(',')]
    for v in values:
        if not math.isfinite(v):
            raise ValueError(f'--grid {spec}: values must be finite, got {v:g}')
        if v <= 0.0:
            raise ValueError(f'--grid {spec}: values must be > 0 ({name} in {unit}), '
                             f'got {v:g}')
    seen = set()
    for v in values:
        if v in seen:
            raise ValueError(f'--grid {spec}: the value {v:g} is given more than once')
        seen.add(v)
    return name, tuple(values)


def parse_grid(specs):
    """The grid of several specifications (:func:`parse_spec`): {name: values}, in order.

    Raises ValueError for a parameter given twice or more than :data:`MAX_DESIGNS` designs.
    """
    grid = {}
    for spec in specs or ():
        name, values = parse_spec(spec)
        if name in grid:
            raise ValueError(f'--grid {name} is given more than once')
        grid[name] = values
    n = n_designs(grid)
    if n > MAX_DESIGNS:
        sizes = ' x '.join(str(len(v)) for v in grid.values())
        raise ValueError(f'--grid spans {n} designs ({sizes}), more than the {MAX_DESIGNS} '
                         f'allowed')
    return grid


def n_designs(grid):
    """Number of designs the grid spans (1 for an empty grid: the base design)."""
    return math.prod(len(v) for v in grid.values())


def grid_points(grid):
    """The designs' parameter values: a list of {name: value} (product order, the first
    parameter of ``grid`` varying slowest; one empty dict for an empty grid)."""
    names = list(grid)
    return [dict(zip(names, combo)) for combo in itertools.product(*grid.values())]


def designs(base_track, grid):
    """The track parameter set of every design of the grid.

    Parameters
    ----------
    base_track : TrackParams
        The design the grid's parameters are changed in (its other fields are kept).
    grid : dict
        {name: values} (:func:`parse_grid`), values in SI units.

    Returns
    -------
    list of TrackParams
        In the order of :func:`grid_points`.

    Raises
    ------
    ParameterError
        TrackParams' own message, when a combination is not a valid track.
    """
    return [base_track.replace(**point) for point in grid_points(grid)]

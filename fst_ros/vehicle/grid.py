"""What the harmonic and the train tables share: a speed grid, its interpolant, table files.

:class:`SpeedGridTable` is the mixin of :class:`~fst_ros.vehicle.table.HarmonicTable` and
:class:`~fst_ros.vehicle.train_table.TrainTable` (dataclasses with ``speeds`` in m/s, ``meta``
and the Hermite ``tangents`` of their data): grid bracketing, the cubic Hermite weights and
interpolation (clamped to the grid), the recorded fst_ros version. :func:`read_table_file` and
:func:`write_table_file` are their ``.npz`` files: no pickles, written atomically (a crash never
leaves a half-written table), a truncated or corrupt file refused with a :class:`TableError`.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

import fst_ros
from fst_ros import hermite


class TableError(ValueError):
    """A table file is missing, corrupt, or does not match the expected parameters."""


def running_version():
    """Version of the running fst_ros (``fst_ros.__version__``)."""
    return fst_ros.__version__


def code_version():
    """What a cached result depends on besides its inputs: ``'<fst_ros version>+<code
    digest>'``, the digest (:func:`fst_ros.compute.shards.code_digest`) of the physics
    sources and of the numpy and scipy versions. Cache keys hold it, so that a physics fix
    rebuilds what the old code cached even when nobody bumps ``__version__``."""
    from fst_ros.compute.shards import code_digest
    return f'{running_version()}+{code_digest()}'


def sha256_of(array):
    """SHA-256 (hex) of an array's bytes (C order)."""
    return hashlib.sha256(np.ascontiguousarray(array).tobytes()).hexdigest()


def check_grid(speeds):
    """Raise TableError unless ``speeds`` (m/s) is a non-empty, finite, strictly increasing
    1-D grid starting at 0 (a stopped train)."""
    if speeds.ndim != 1 or speeds.size < 1:
        raise TableError('the speed grid must be a non-empty 1-D array')
    if not np.isfinite(speeds).all():
        raise TableError('the speed grid contains NaN or inf')
    if speeds[0] != 0.0:
        raise TableError(f'the speed grid must start at 0 m/s (a stopped train), starts at '
                         f'{speeds[0]}')
    if speeds.size > 1 and not np.all(np.diff(speeds) > 0):
        bad = int(np.flatnonzero(np.diff(speeds) <= 0)[0])
        raise TableError(f'the speed grid is not strictly increasing at index {bad + 1} '
                         f'({speeds[bad]} -> {speeds[bad + 1]} m/s)')


class SpeedGridTable:
    """Mixin of the tables: ``speeds`` (m/s, from 0, increasing) and ``_speed_list`` (the same
    as a list, for :func:`fst_ros.hermite.locate`), ``meta``, ``tangents``."""

    def _checked(self, name, values, lead):
        """``values`` as complex, checked: the grid (:func:`check_grid`), shape ``lead`` +
        (2S+1, 2S+1) with ``lead[0]`` the number of speeds, finite; TableError otherwise."""
        check_grid(self.speeds)
        values = np.asarray(values, dtype=complex)
        k = len(lead)
        if values.ndim != k + 2 or values.shape[:k] != tuple(lead) or \
                values.shape[k] != values.shape[k + 1] or values.shape[k] % 2 != 1:
            raise TableError(f'{name} has shape {values.shape}, expected {tuple(lead)} + '
                             f'(2S+1, 2S+1)')
        if not np.isfinite(values).all():
            raise TableError(f'{name} contains NaN or inf')
        return values

    @property
    def max_speed(self):
        """Highest grid speed (m/s)."""
        return float(self.speeds[-1])

    @property
    def fst_ros_version(self):
        """fst_ros version that built the table (None if not recorded)."""
        return self.meta.get('fst_ros_version')

    def version_note(self):
        """' (built by fst_ros X, running Y)' when the table is another version's, else ''."""
        if self.fst_ros_version is not None and self.fst_ros_version != running_version():
            return f' (built by fst_ros {self.fst_ros_version}, running {running_version()})'
        return ''

    def bracket(self, speed):
        """(i, u, h): grid interval i, position u in [0, 1] in it, its width h (m/s)."""
        v = min(max(float(speed), 0.0), self.max_speed)
        if self.speeds.size == 1:
            return 0, 0.0, 0.0
        return hermite.locate(self._speed_list, v)

    def hermite_weights(self, speed):
        """Indices and weights: X(v) = sum_k w_k B_k with B = (X_i, T_i, X_i+1, T_i+1)."""
        i, u, h = self.bracket(speed)
        if self.speeds.size == 1:
            return i, np.array([1.0, 0.0, 0.0, 0.0])
        return i, hermite.basis(float(u), h)

    def interpolate(self, values, speed):
        """values(v) by cubic Hermite interpolation in speed (clamped to the grid); ``values``
        is the table's data on the grid (shape (n_speeds, ...)), ``self.tangents`` its
        tangents."""
        i, w = self.hermite_weights(speed)
        if self.speeds.size == 1:
            return values[0].copy()
        T = self.tangents
        return w[0] * values[i] + w[1] * T[i] + w[2] * values[i + 1] + w[3] * T[i + 1]


def write_table_file(path, header, **arrays):
    """Write ``header`` (JSON) and the arrays to ``path`` (.npz), atomically; returns the path.

    The file is written to a temporary of this writer's own in the same directory
    (``.<name>.<random>.partial``) and renamed over ``path``: a reader sees the old file or
    the whole new one, and two processes writing one cache entry at once (two nodes, two
    test workers) leave one writer's whole file, never their interleaved bytes. A failed
    write removes its temporary.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f'.{path.name}.', suffix='.partial', dir=path.parent)
    try:
        with os.fdopen(fd, 'wb') as fh:
            np.savez(fh, header=np.array(json.dumps(header, sort_keys=True)), **arrays)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def read_table_file(path, required):
    """(arrays dict, header dict) of a table file; TableError if it is missing, unreadable
    (truncated or corrupt), has no JSON header or lacks one of the ``required`` arrays."""
    path = Path(path)
    if not path.is_file():
        raise TableError(f'{path}: no such table file')
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError, KeyError) as exc:
        raise TableError(f'{path}: not a readable table (truncated or corrupt?): '
                         f'{exc}') from None
    missing = ({'header'} | set(required)) - set(arrays)
    if missing:
        raise TableError(f'{path}: missing arrays {sorted(missing)}')
    try:
        header = json.loads(str(arrays['header']))
    except json.JSONDecodeError as exc:
        raise TableError(f'{path}: corrupt header: {exc}') from None
    return arrays, header


def load_or_build(path, *, cached, key, load, build, log):
    """The cache policy of the tables: load ``path`` or build and save it; (table, path).

    ``load(path)`` reads and verifies a table (TableError if it cannot), ``build()`` computes
    one. A cached file (``cached``: ``path`` is the cache path of the request) must also record
    the request's ``key`` in ``meta['table_key']``; a file that fails either way is rebuilt in
    its place. ``log`` receives one line per load / build.
    """
    path = Path(path)
    try:
        table = load(path)
        if cached and table.meta.get('table_key') != key:
            raise TableError(f'the cached table was built for another request (fst_ros '
                             f'{table.fst_ros_version}, quadrature '
                             f'{table.meta.get("quadrature")}, check_every '
                             f'{table.meta.get("check_every")})')
        log(f'loaded {path}: {table.describe()}')
        return table, path
    except TableError as exc:
        if path.exists():
            log(f'rebuilding {path}: {exc}')
    table = build()
    table.save(path)
    log(f'built {path} in {table.meta["build_seconds"]:.1f} s: {table.describe()}')
    return table, path

"""Content-addressed shards: one file per computed job, named by the hash of what it computed.

A shard holds the result of ``func(job)`` for one job of a build (one speed of a harmonic
table, one (speed, Bloch parameter) row of a roughness table, one design point of a sweep). Its
name is the SHA-256 of :func:`job_key`'s canonical description of the function, the job's
inputs and the code that computes it (:func:`code_digest`: the physics sources, numpy and scipy
versions), so

- a build that was killed resumes where it stopped: finished jobs are read, not recomputed;
- two builds that share jobs (the same design in two sweeps, the receptances of one speed in a
  table and a DMF curve) compute them once;
- a shard is never reused by other code, other settings or another design.

Files are ``<root>/<key[:2]>/<key>.npz``: numpy arrays and a JSON tree of the result's structure
(tuples, lists, dicts with str keys, floats, ints, bools, None, str, numpy scalars and arrays;
:func:`pack` / :func:`unpack`), no pickles, so a shard read back equals the computed result bit
for bit. A shard is complete or absent:

- it is written into a temporary file beside it (``.tmp-<pid>-<host>-*.npz``), flushed to the
  disk (``fsync``: after a crash of the machine the name never refers to blocks that were not
  written) and renamed onto its name (``os.replace``, atomic): a reader opens the whole shard
  or finds none, and a writer killed mid-write (SIGKILL runs no handler) leaves only its
  temporary file;
- temporary files are never shards (:meth:`ShardStore.count` and :meth:`ShardStore.get` see
  only ``<key>.npz``); :meth:`ShardStore.clean` removes those whose writer is gone (a process
  of this host and pid namespace that no longer runs, or any file older than
  :data:`STALE_TEMPORARY_SECONDS`), and :func:`fst_ros.compute.tasks.run_jobs` calls it the
  first time it uses a store, so the build that resumes a killed one removes what the killed
  one left. A live writer's temporary file is never removed: two builds may share a store;
- a shard that cannot be read anyway (truncated or corrupt: another program, a disk error;
  another key) is deleted and recomputed.

Shards are written by the process that runs :func:`~fst_ros.compute.tasks.run_jobs` (the CLI),
never by the workers, which only return results (:mod:`fst_ros.compute.backends`: and no worker
outlives that process). The directory may be deleted at any time; nothing else refers to it.

The standard library and the libraries we use do not serve here: ``joblib.Memory`` pickles
results and hashes inputs by pickle bytes (not stable across processes for dataclasses holding
floats that print alike), dask caches (``cachey``, ``graphchain``) are in-memory or per graph;
these 300 lines make resumption deterministic.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
import socket
import tempfile
import time
import zipfile
from functools import lru_cache
from pathlib import Path

import numpy as np

FORMAT = 1
#: seconds after which a temporary file is removed whoever wrote it (a shard is written in
#: milliseconds; the writer of an older one is gone, on any host sharing the store)
STALE_TEMPORARY_SECONDS = 3600.0
#: the name of a shard: its key (SHA-256, hex)
_SHARD = re.compile(r'[0-9a-f]{64}\.npz')
#: the name of a temporary file: its writer's pid and host (:func:`_temporary_prefix`)
_TEMPORARY = re.compile(r'\.tmp-(\d+)-([0-9a-f]{12})-.*')
#: the sub-packages whose sources make up :func:`code_digest` (the physics the jobs run)
PHYSICS = ('track', 'vehicle', 'roughness', 'invert', 'design', 'timedomain', 'compute')
#: top-level modules of the physics layer also hashed
PHYSICS_MODULES = ('hermite.py', 'paramset.py', 'blas.py', '__init__.py')


class ShardError(ValueError):
    """A job or result that cannot be described canonically (a type the encoder does not know)."""


@lru_cache(maxsize=1)
def code_digest():
    """SHA-256 (hex) of the physics sources (:data:`PHYSICS`), fst_ros', numpy's and scipy's
    versions: any edit of the code that computes a job gives its shards new names."""
    import scipy

    import fst_ros
    root = Path(fst_ros.__file__).resolve().parent
    files = [root / m for m in PHYSICS_MODULES]
    for sub in PHYSICS:
        files += sorted((root / sub).rglob('*.py'))
    h = hashlib.sha256()
    h.update(f'{fst_ros.__version__} numpy {np.__version__} scipy {scipy.__version__}'.encode())
    for f in files:
        if f.is_file():
            h.update(str(f.relative_to(root)).encode() + b'\0' + f.read_bytes() + b'\0')
    return h.hexdigest()


def canonical(obj):
    """A JSON-able description of ``obj`` that two equal inputs share exactly.

    Floats by ``float.hex`` (exact), arrays by dtype, shape and the SHA-256 of their bytes,
    dataclasses by class name and fields; ShardError for anything else.
    """
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, (int, np.integer)):
        return {'i': int(obj)}
    if isinstance(obj, (float, np.floating)):
        return {'f': float(obj).hex()}
    if isinstance(obj, (complex, np.complexfloating)):
        return {'c': [float(obj.real).hex(), float(obj.imag).hex()]}
    if isinstance(obj, np.ndarray):
        if obj.dtype == object:
            raise ShardError('object arrays cannot be described canonically')
        a = np.ascontiguousarray(obj)
        return {'a': [a.dtype.str, list(a.shape), hashlib.sha256(a.tobytes()).hexdigest()]}
    if isinstance(obj, (tuple, list)):
        return {'t' if isinstance(obj, tuple) else 'l': [canonical(x) for x in obj]}
    if isinstance(obj, dict):
        if not all(isinstance(k, str) for k in obj):
            raise ShardError('dict keys must be str')
        return {'d': {k: canonical(obj[k]) for k in sorted(obj)}}
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        cls = type(obj)
        return {'dc': f'{cls.__module__}.{cls.__qualname__}',
                'v': {f.name: canonical(getattr(obj, f.name))
                      for f in dataclasses.fields(obj)}}
    raise ShardError(f'cannot describe a {type(obj).__name__} canonically (jobs must be '
                     'dataclasses, tuples, lists, dicts, numbers, str or numpy arrays)')


def job_key(func, job):
    """SHA-256 (hex) naming the result of ``func(job)``: the function's qualified name, the
    job (:func:`canonical`) and the code (:func:`code_digest`)."""
    doc = {'format': FORMAT, 'code': code_digest(),
           'func': f'{func.__module__}.{func.__qualname__}', 'job': canonical(job)}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, separators=(',', ':'))
                          .encode()).hexdigest()


def pack(result):
    """(tree, arrays): the JSON tree of ``result`` and its numpy arrays (``a0``, ``a1``, ...)."""
    arrays = {}

    def enc(x):
        if x is None or isinstance(x, (bool, str)):
            return x
        if isinstance(x, (np.ndarray, np.generic)):     # before float: np.float64 is a float
            if np.asarray(x).dtype == object:
                raise ShardError('object arrays cannot be stored in a shard')
            name = f'a{len(arrays)}'
            arrays[name] = np.asarray(x)
            return {'a': name, 'scalar': isinstance(x, np.generic)}
        if isinstance(x, int):
            return {'i': x}
        if isinstance(x, float):
            return {'f': x.hex()}
        if isinstance(x, complex):
            return {'c': [x.real.hex(), x.imag.hex()]}
        if isinstance(x, (tuple, list)):
            return {'t' if isinstance(x, tuple) else 'l': [enc(v) for v in x]}
        if isinstance(x, dict) and all(isinstance(k, str) for k in x):
            return {'d': [[k, enc(v)] for k, v in x.items()]}
        raise ShardError(f'cannot store a {type(x).__name__} in a shard')
    return enc(result), arrays


def unpack(tree, arrays):
    """The result :func:`pack` described (the inverse, bit for bit)."""
    def dec(x):
        if x is None or isinstance(x, (bool, str)):
            return x
        if 'i' in x:
            return int(x['i'])
        if 'f' in x:
            return float.fromhex(x['f'])
        if 'c' in x:
            return complex(float.fromhex(x['c'][0]), float.fromhex(x['c'][1]))
        if 'a' in x:
            a = arrays[x['a']]
            return a[()] if x['scalar'] else a
        if 't' in x:
            return tuple(dec(v) for v in x['t'])
        if 'l' in x:
            return [dec(v) for v in x['l']]
        return {k: dec(v) for k, v in x['d']}
    return dec(tree)


@lru_cache(maxsize=1)
def _host():
    """This host and pid namespace (where the writer's pid means that process), as they
    appear in the temporary files' names (12 hex digits): containers sharing a store and a
    hostname have pid namespaces of their own."""
    try:
        namespace = os.readlink('/proc/self/ns/pid')
    except OSError:                                # pragma: no cover - not Linux
        namespace = ''
    return hashlib.sha256(f'{socket.gethostname()}\0{namespace}'.encode()).hexdigest()[:12]


def _temporary_prefix():
    """Prefix of this process's temporary files: ``.tmp-<pid>-<host>-``."""
    return f'.tmp-{os.getpid()}-{_host()}-'


def _running(pid):
    """Whether a process ``pid`` runs on this host (True when that cannot be told)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:            # EPERM: it runs, as another user
        return True
    return True


class ShardStore:
    """The shards under ``root`` (created when the first shard is written).

    ``get(key)`` returns ``(True, result)`` or ``(False, None)``; ``put(key, result)`` writes
    atomically (module docstring). ``corrupt`` counts the unreadable shards found (deleted,
    then recomputed); ``clean()`` removes the temporary files of writers that are gone.
    """

    def __init__(self, root):
        self.root = Path(root)
        self.corrupt = 0
        self.cleaned = None     #: temporary files removed by :meth:`clean` (None: not run)

    def path(self, key):
        """File of the shard ``key``."""
        return self.root / key[:2] / f'{key}.npz'

    def __contains__(self, key):
        return self.path(key).is_file()

    def get(self, key):
        """(found, result) of the shard ``key``; an unreadable shard is deleted (not found)."""
        p = self.path(key)
        if not p.is_file():
            return False, None
        try:
            with np.load(p, allow_pickle=False) as z:
                head = json.loads(bytes(z['_head']).decode())
                if head.get('key') != key or head.get('format') != FORMAT:
                    raise ValueError('another key')
                arrays = {n: z[n] for n in z.files if n != '_head'}
            return True, unpack(head['tree'], arrays)
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            self.corrupt += 1
            p.unlink(missing_ok=True)
            return False, None

    def put(self, key, result):
        """Write the shard ``key`` (atomically); returns its path."""
        tree, arrays = pack(result)
        head = json.dumps({'format': FORMAT, 'key': key, 'tree': tree}).encode()
        p = self.path(key)
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=_temporary_prefix(), suffix='.npz', dir=p.parent)
        try:
            with os.fdopen(fd, 'wb') as f:
                np.savez(f, _head=np.frombuffer(head, dtype=np.uint8), **arrays)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, p)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return p

    def _files(self):
        """The files of the store's sub-directories (``<key[:2]>/``)."""
        try:
            subs = [sub for sub in self.root.iterdir() if len(sub.name) == 2 and sub.is_dir()]
        except (FileNotFoundError, NotADirectoryError):   # no store (yet, or any more)
            return
        for sub in subs:
            try:
                yield from sub.iterdir()
            except FileNotFoundError:                     # deleted meanwhile
                continue

    def count(self):
        """Number of shards stored (temporary files of writers are not shards)."""
        return sum(1 for p in self._files() if _SHARD.fullmatch(p.name))

    def clean(self, *, now=None):
        """Remove the temporary files whose writer is gone: written by a process of this host
        that no longer runs, or older than :data:`STALE_TEMPORARY_SECONDS`; returns how many.
        A live writer's file is kept (its rename would fail)."""
        now = time.time() if now is None else now
        host, removed = _host(), 0
        for p in list(self._files()):
            m = _TEMPORARY.fullmatch(p.name)
            if m is None:
                continue
            try:
                dead = m.group(2) == host and not _running(int(m.group(1)))
                if dead or now - p.stat().st_mtime > STALE_TEMPORARY_SECONDS:
                    p.unlink()
                    removed += 1
            except FileNotFoundError:              # renamed or removed meanwhile
                continue
        self.cleaned = (self.cleaned or 0) + removed
        return removed

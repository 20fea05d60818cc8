"""The table cache: keys cover code and settings, stale entries are rebuilt, own files kept."""
import dataclasses

import numpy as np

import fst_ros
from fst_ros.track.params import TrackParams
from fst_ros.track.periodic_fourier import QuadratureSettings
from fst_ros.vehicle import cache
from fst_ros.vehicle.params import VehicleParams
from fst_ros.vehicle.table import DEFAULT_CHECK_EVERY, HarmonicTable, table_key


TINY = np.array([0.0, 10.0, 20.0]) / 3.6          # m/s: a 3-speed grid, S = 2, built in < 1 s


def _tiny(**kw):
    return dict(track=TrackParams.reference(), vehicle=VehicleParams.reference(),
                speeds=TINY, **kw)


def test_cache_key_covers_version_quadrature_and_checks(monkeypatch):
    base = table_key(**_tiny(S=2, tol=1e-4, settings=QuadratureSettings(),
                                check_every=DEFAULT_CHECK_EVERY))
    # the defaults are the explicit defaults
    assert table_key(**_tiny(S=2, tol=1e-4)) == base
    # every quadrature field, the checks and the fst_ros version change the key
    for f in dataclasses.fields(QuadratureSettings):
        value = getattr(QuadratureSettings(), f.name)
        changed = QuadratureSettings(**{f.name: type(value)(value * 2)})
        assert table_key(**_tiny(S=2, tol=1e-4, settings=changed)) != base, f.name
    assert table_key(**_tiny(S=2, tol=1e-4, check_every=DEFAULT_CHECK_EVERY + 1)) != base
    path = cache.cached_table_path(TrackParams.reference(), VehicleParams.reference(), TINY, 2)
    monkeypatch.setattr(fst_ros, '__version__', '99.0')
    assert table_key(**_tiny(S=2, tol=1e-4)) != base
    assert cache.cached_table_path(TrackParams.reference(), VehicleParams.reference(), TINY,
                                2) != path


def test_cached_table_of_other_code_or_settings_is_rebuilt(tmp_path, monkeypatch):
    monkeypatch.setenv('FST_ROS_CACHE', str(tmp_path / 'cache'))
    track, vehicle = TrackParams.reference(), VehicleParams.reference()
    logs = []
    kw = dict(S=2, workers=1, log=logs.append)
    table, path = cache.get_or_build(track, vehicle, TINY, **kw)
    assert path.parent == tmp_path / 'cache' and 'built' in logs[-1]
    assert table.meta['fst_ros_version'] == fst_ros.__version__
    assert table.meta['quadrature'] == dataclasses.asdict(QuadratureSettings())
    assert cache.get_or_build(track, vehicle, TINY, **kw)[1] == path
    assert 'loaded' in logs[-1]
    # other quadrature settings: another cache entry, built with (and recording) them
    fine = QuadratureSettings(rtol=1e-7)
    t2, p2 = cache.get_or_build(track, vehicle, TINY, settings=fine, **kw)
    assert p2 != path and 'built' in logs[-1] and t2.meta['quadrature']['rtol'] == 1e-7
    # a new fst_ros version does not reuse the old cached table
    monkeypatch.setattr(fst_ros, '__version__', '99.0')
    t3, p3 = cache.get_or_build(track, vehicle, TINY, **kw)
    assert p3 != path and 'built' in logs[-1] and t3.meta['fst_ros_version'] == '99.0'
    # a cache file whose recorded request differs from its name (e.g. copied there) is rebuilt
    path.replace(p3)
    t4, _ = cache.get_or_build(track, vehicle, TINY, **kw)
    assert 'rebuilding' in logs[-2] and 'built' in logs[-1]
    assert t4.meta['fst_ros_version'] == '99.0'


def test_own_table_file_of_another_version_is_loaded_and_reported(tmp_path, monkeypatch):
    track, vehicle = TrackParams.reference(), VehicleParams.reference()
    out = str(tmp_path / 'mine.npz')                 # a str path is accepted
    logs = []
    table, path = cache.get_or_build(track, vehicle, TINY, S=2, workers=1, path=out,
                                          log=logs.append)
    assert path == tmp_path / 'mine.npz' and path.is_file() and 'built' in logs[-1]
    monkeypatch.setattr(fst_ros, '__version__', '99.0')
    again, _ = cache.get_or_build(track, vehicle, TINY, S=2, workers=1, path=out,
                                       log=logs.append)
    assert 'loaded' in logs[-1] and again.digest() == table.digest()
    assert f'built by fst_ros {table.meta["fst_ros_version"]}' in logs[-1]
    assert '99.0' in logs[-1]
    loaded = HarmonicTable.load(out)
    assert loaded.fst_ros_version == table.meta['fst_ros_version']


def _section_key(vehicle):
    """The roughness section key of one fixed request for ``vehicle`` (a stub table: the key
    reads only its ``meta['table_key']``)."""
    from types import SimpleNamespace

    from fst_ros.roughness import online
    from fst_ros.roughness.profile import RoughnessProfile
    profile = RoughnessProfile(x0=0.0, dx=0.05, r=np.sin(np.arange(100.0)))
    table = SimpleNamespace(meta={'table_key': 'k'})
    return online.section_key(TrackParams.reference(), vehicle, table, profile, 0.0, TINY[1:],
                              6.0)


def _every_cache_key(table_file):
    """The keys of the five caches (harmonic, train, roughness and invert tables, roughness
    sections) for one fixed request each."""
    from fst_ros.invert.online import invert_table_key
    from fst_ros.roughness import table as rt
    from fst_ros.vehicle.params import TrainParams
    from fst_ros.vehicle.train_table import train_table_key
    track, half = TrackParams.reference(), VehicleParams.reference()
    source = HarmonicTable.load(table_file, track=track, vehicle=half)
    return dict(
        harmonic=table_key(**_tiny(S=2, tol=1e-4)),
        train=train_table_key(track, TrainParams.reference(), TINY, S=2),
        roughness=rt.table_key(track, [0.0], TINY, n_mu=4, band=8, lambda_min=0.1,
                               f_max=None, settings=QuadratureSettings()),
        invert=invert_table_key(source),
        section=_section_key(half))


def test_every_cache_key_covers_the_code_not_only_the_version(monkeypatch, small_table_file):
    """A physics fix without a version bump must not reuse what the old code cached: every
    key holds the code digest (compute.shards.code_digest, the physics sources)."""
    from fst_ros.compute import shards
    base = _every_cache_key(small_table_file)
    assert len(set(base.values())) == 5
    monkeypatch.setattr(shards, 'code_digest', lambda: 'edited physics')
    other = _every_cache_key(small_table_file)
    assert {name: other[name] != key for name, key in base.items()} == dict.fromkeys(base, True)


def test_a_section_key_covers_every_vehicle_parameter():
    """The section's forces depend on every vehicle parameter (masses, suspension, kH)."""
    half = VehicleParams.reference()
    base = _section_key(half)
    for f in dataclasses.fields(VehicleParams):
        value = getattr(half, f.name)
        if isinstance(value, float):
            assert _section_key(half.replace(**{f.name: 1.5 * value})) != base, f.name
    assert _section_key(half.replace(kH=1.0e9)) != base


def _write_many(path, value, n):
    from fst_ros.vehicle.grid import write_table_file
    for _ in range(n):
        write_table_file(path, {'value': value}, data=np.full(200_000, float(value)))


def test_concurrent_writers_of_one_cache_entry_leave_a_whole_file(tmp_path):
    """Two processes building the same table into one cache (two nodes, two test workers)
    wrote through the same temporary name: their bytes interleaved and the entry could be
    corrupt. Each writer has a temporary of its own; the entry is always one writer's."""
    import multiprocessing

    from fst_ros.vehicle.grid import read_table_file
    path = tmp_path / 'entry.npz'
    ctx = multiprocessing.get_context('spawn')
    procs = [ctx.Process(target=_write_many, args=(path, value, 40)) for value in (1, 2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(timeout=120)
    assert [p.exitcode for p in procs] == [0, 0]
    arrays, header = read_table_file(path, ['data'])
    assert header['value'] in (1, 2) and np.all(arrays['data'] == header['value'])
    assert sorted(p.name for p in tmp_path.iterdir()) == ['entry.npz']

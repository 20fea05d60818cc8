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

"""fst-precompute and fst-dmf command lines."""
import csv
import dataclasses
import time

import numpy as np

import fst_ros
from fst_ros.track.params import TrackParams
from fst_ros.track.periodic_fourier import QuadratureSettings
from fst_ros.cli import dmf as dmf_cli, precompute as precompute_cli
from fst_ros.vehicle import dmf, precompute
from fst_ros.vehicle import table as tb
from fst_ros.vehicle.params import VehicleParams
from fst_ros.vehicle.table import HarmonicTable


def test_precompute_builds_then_reuses(tmp_path, capsys):
    out = tmp_path / 'table.npz'
    args = ['--out', str(out), '--max-kmh', '30', '--step-kmh', '10', '--S', '4',
            '--no-progress', '--workers', '1']
    assert precompute_cli.main(args) == 0
    first = capsys.readouterr().out
    assert 'built' in first and out.is_file()
    table = HarmonicTable.load(out)
    assert table.S == 4 and np.allclose(table.speeds * 3.6, [0, 10, 20, 30])
    assert precompute_cli.main(args) == 0
    assert 'loaded' in capsys.readouterr().out          # second run: from the file
    out.write_bytes(out.read_bytes()[:200])             # damage it: rebuilt with a reason
    assert precompute_cli.main(args) == 0
    assert 'rebuilding' in capsys.readouterr().out
    HarmonicTable.load(out)


def test_precompute_rejects_bad_arguments(tmp_path, capsys):
    assert precompute_cli.main(['--out', str(tmp_path / 'x.npz'), '--max-kmh', '-5']) == 2
    assert 'positive' in capsys.readouterr().err


def test_dmf_cli_writes_curves(tmp_path):
    assert dmf_cli.main(['--out', str(tmp_path), '--max-kmh', '200', '--step-kmh', '50', '--S', '8',
                     '--no-progress', '--workers', '1']) == 0
    with open(tmp_path / 'dmf_vs_speed.csv') as fh:
        rows = list(csv.DictReader(fh))
    assert {r['zeta'] for r in rows} == {'0.1', '0.5'}
    for r in rows:
        assert float(r['dmf_max']) >= 1.0 - 1e-12 >= float(r['dmf_min']) - 2e-12
    at0 = [r for r in rows if float(r['speed_kmh']) == 0.0]
    assert all(abs(float(r['dmf_max']) - 1) < 1e-9 for r in at0)
    assert (tmp_path / 'dmf_vs_speed.png').stat().st_size > 10_000


def test_resonance_speeds():
    got = dmf.resonance_speeds([2.0, 15.0], 6.0, 50.0, n_max=2)
    assert [round(v, 6) for v, _, _ in got] == [6.0, 12.0, 45.0]


# -- cache keys: a table is reused only for the code and settings that built it ---------------

TINY = np.array([0.0, 10.0, 20.0]) / 3.6          # m/s: a 3-speed grid, S = 2, built in < 1 s


def _tiny(**kw):
    return dict(track=TrackParams.reference(), vehicle=VehicleParams.reference(),
                speeds=TINY, **kw)


def test_cache_key_covers_version_quadrature_and_checks(monkeypatch):
    base = tb.table_key(**_tiny(S=2, tol=1e-4, settings=QuadratureSettings(),
                                check_every=tb.DEFAULT_CHECK_EVERY))
    # the defaults are the explicit defaults
    assert tb.table_key(**_tiny(S=2, tol=1e-4)) == base
    # every quadrature field, the checks and the fst_ros version change the key
    for f in dataclasses.fields(QuadratureSettings):
        value = getattr(QuadratureSettings(), f.name)
        changed = QuadratureSettings(**{f.name: type(value)(value * 2)})
        assert tb.table_key(**_tiny(S=2, tol=1e-4, settings=changed)) != base, f.name
    assert tb.table_key(**_tiny(S=2, tol=1e-4, check_every=tb.DEFAULT_CHECK_EVERY + 1)) != base
    path = tb.cached_table_path(TrackParams.reference(), VehicleParams.reference(), TINY, 2)
    monkeypatch.setattr(fst_ros, '__version__', '99.0')
    assert tb.table_key(**_tiny(S=2, tol=1e-4)) != base
    assert tb.cached_table_path(TrackParams.reference(), VehicleParams.reference(), TINY,
                                2) != path


def test_cached_table_of_other_code_or_settings_is_rebuilt(tmp_path, monkeypatch):
    monkeypatch.setenv('FST_ROS_CACHE', str(tmp_path / 'cache'))
    track, vehicle = TrackParams.reference(), VehicleParams.reference()
    logs = []
    kw = dict(S=2, workers=1, log=logs.append)
    table, path = precompute.get_or_build(track, vehicle, TINY, **kw)
    assert path.parent == tmp_path / 'cache' and 'built' in logs[-1]
    assert table.meta['fst_ros_version'] == fst_ros.__version__
    assert table.meta['quadrature'] == dataclasses.asdict(QuadratureSettings())
    assert precompute.get_or_build(track, vehicle, TINY, **kw)[1] == path
    assert 'loaded' in logs[-1]
    # other quadrature settings: another cache entry, built with (and recording) them
    fine = QuadratureSettings(rtol=1e-7)
    t2, p2 = precompute.get_or_build(track, vehicle, TINY, settings=fine, **kw)
    assert p2 != path and 'built' in logs[-1] and t2.meta['quadrature']['rtol'] == 1e-7
    # a new fst_ros version does not reuse the old cached table
    monkeypatch.setattr(fst_ros, '__version__', '99.0')
    t3, p3 = precompute.get_or_build(track, vehicle, TINY, **kw)
    assert p3 != path and 'built' in logs[-1] and t3.meta['fst_ros_version'] == '99.0'
    # a cache file whose recorded request differs from its name (e.g. copied there) is rebuilt
    path.replace(p3)
    t4, _ = precompute.get_or_build(track, vehicle, TINY, **kw)
    assert 'rebuilding' in logs[-2] and 'built' in logs[-1]
    assert t4.meta['fst_ros_version'] == '99.0'


def test_own_table_file_of_another_version_is_loaded_and_reported(tmp_path, monkeypatch):
    track, vehicle = TrackParams.reference(), VehicleParams.reference()
    out = str(tmp_path / 'mine.npz')                 # a str path is accepted
    logs = []
    table, path = precompute.get_or_build(track, vehicle, TINY, S=2, workers=1, path=out,
                                          log=logs.append)
    assert path == tmp_path / 'mine.npz' and path.is_file() and 'built' in logs[-1]
    monkeypatch.setattr(fst_ros, '__version__', '99.0')
    again, _ = precompute.get_or_build(track, vehicle, TINY, S=2, workers=1, path=out,
                                       log=logs.append)
    assert 'loaded' in logs[-1] and again.digest() == table.digest()
    assert f'built by fst_ros {table.meta["fst_ros_version"]}' in logs[-1]
    assert '99.0' in logs[-1]
    loaded = HarmonicTable.load(out)
    assert loaded.fst_ros_version == table.meta['fst_ros_version']


def test_unwritable_outputs_are_refused_before_any_work(tmp_path, capsys):
    """fst-precompute built the whole table, then died with a traceback on the save."""
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    t0 = time.perf_counter()
    assert precompute_cli.main(['--out', str(blocker / 't.npz'), '--max-kmh', '10',
                            '--no-progress']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'cannot write there' in err[0]
    assert precompute_cli.main(['--out', str(tmp_path), '--no-progress']) == 2
    assert 'is a directory' in capsys.readouterr().err
    assert dmf_cli.main(['--out', str(blocker / 'dmf'), '--no-progress']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'cannot write there' in err[0]
    assert time.perf_counter() - t0 < 5.0            # refused at once, nothing computed

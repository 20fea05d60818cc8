"""Benchmark of the force on the invert online (issue 14): table build and per-update cost.

For the half vehicle and the reference car on the node's default grid (0-120 km/h, 1 km/h,
S auto), in one run: the harmonic (train) table build and the complete invert table build
(:func:`fst_ros.invert.online.get_or_build_invert_table`, every speed, 2 workers) into a
temporary cache, their sizes; one lazily computed speed in this process. Then per update
(median, p99; one BLAS thread) at constant speed and braking at 1 m/s^2 sampled at 50 Hz
(a re-solve every update), floating slab everywhere: the online solver's update alone
(the "smooth update"), the loaded slabs (:meth:`fst_ros.predict.invert.Invert.evaluate`)
alone, their messages (:func:`fst_ros.msgs.payloads.invert_payloads`), and the engine's
whole update (``on_position``) with the invert on and off: the ratios are of the same run.
"""
import argparse
import os
import tempfile
import time

import numpy as np
from threadpoolctl import threadpool_limits

from fst_ros.invert.online import (InvertTable, empty_table,
                                   get_or_build_invert_table)
from fst_ros.msgs.payloads import invert_payloads
from fst_ros.predict.engine import EngineConfig, PredictorEngine
from fst_ros.predict.invert import Invert
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.cache import get_or_build
from fst_ros.vehicle.params import TrainParams, VehicleParams
from fst_ros.vehicle.table import speed_grid
from fst_ros.vehicle.train_table import get_or_build_train_table


def _builds(name, track, vehicle, build):
    t0 = time.perf_counter()
    table, path = build(track, vehicle, speed_grid(120 / 3.6, 1 / 3.6), workers=2,
                        log=lambda m: None)
    t_h = time.perf_counter() - t0
    t0 = time.perf_counter()
    inv, ipath = get_or_build_invert_table(table, workers=2, log=lambda m: None)
    t_i = time.perf_counter() - t0
    lazy = empty_table(table)
    t0 = time.process_time()
    with threadpool_limits(limits=1):
        lazy.fill(table, [60], workers=1)
    t_one = time.process_time() - t0
    print(f'{name}: harmonic table {t_h:.1f} s ({path.stat().st_size / 1e6:.1f} MB); invert '
          f'table {t_i:.1f} s wall on 2 workers ({t_i / t_h:.2f}x), '
          f'{ipath.stat().st_size / 1e6:.1f} MB, {inv.describe()}; one speed in this process '
          f'{t_one:.2f} s CPU')
    return table, inv, ipath


def _updates(name, table, inv, path, n):
    L = table.track.L
    invert = Invert('on', inv, table, '', False,
                    0.0 if not hasattr(table, 'model') else
                    float(table.model.offsets[table.model.reversed_order()[0]]))
    for case, speeds in (('constant 54 km/h', np.full(n, 15.0)),
                         ('braking 1 m/s^2', np.maximum(30.0 - 0.02 * np.arange(n), 2.0))):
        xs = 100.0 + np.cumsum(speeds * 0.02)
        lat = {k: [] for k in ('smooth update', 'invert part', 'invert messages',
                               'engine, invert off', 'engine, invert on')}
        own = Invert('on', InvertTable.load(path), table, '', False, invert.lead)  # own cache
        engines = {on: PredictorEngine(table, EngineConfig(), invert=own if on else None)
                   for on in (False, True)}
        solver = engines[False].solver.__class__(table, engines[False].config.solver)
        with threadpool_limits(limits=1):
            for k in range(n):
                stamp = 10 ** 18 + k * 20_000_000
                t = stamp / 1e9
                a = time.perf_counter()
                pred = solver.update(speeds[k], xs[k], t)
                b = time.perf_counter()
                load = invert.evaluate(engines[True].config.layout, xs[k], speeds[k],
                                       pred.speed)
                c = time.perf_counter()
                lat['smooth update'].append(b - a)
                lat['invert part'].append(c - b)
                for on, eng in engines.items():
                    eng.on_speed(stamp, '', speeds[k], stamp)
                    d = time.perf_counter()
                    out = eng.on_position(stamp, '', xs[k], stamp)
                    e = time.perf_counter()
                    lat[f'engine, invert {"on" if on else "off"}'].append(e - d)
                f = time.perf_counter()
                invert_payloads(out, 'track')
                lat['invert messages'].append(time.perf_counter() - f)
                assert load is not None and len(load.names) >= 5
        ref = np.median(lat['smooth update'])
        off = np.median(lat['engine, invert off'])
        print(f'{name}, {case} ({len(load.names)} loaded slabs, {L:g} m slabs):')
        for key, vals in lat.items():
            v = np.array(vals) * 1e6
            print(f'  {key:>19}: median {np.median(v):6.1f} us  p99 '
                  f'{np.percentile(v, 99):6.1f} us  ({np.median(v) / (ref * 1e6):.2f}x the '
                  f'smooth update, {np.median(v) / (off * 1e6):.2f}x the engine without invert)')


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--updates', type=int, default=3000)
    opts = parser.parse_args()
    # a fresh cache (set before the worker processes start; not at import: they import this)
    os.environ['FST_ROS_CACHE'] = tempfile.mkdtemp(prefix='fst_bench_invert_')
    track = TrackParams.reference()
    half = _builds('half vehicle', track, VehicleParams.reference(), get_or_build)
    car = _builds('car', track, TrainParams.reference(), get_or_build_train_table)
    _updates('half vehicle', *half, opts.updates)
    _updates('car', *car, opts.updates)


if __name__ == '__main__':
    main()

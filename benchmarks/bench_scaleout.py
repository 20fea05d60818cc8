"""Benchmark of the scale-out (issue 15): workers, scheduler overhead, shards, a model for N.

In one run, nothing cached:

1. the reference roughness table (16 speeds 5-120 km/h x 32 mu, one wheelset, the node's; a
   build of about 2.5 CPU minutes) on a local pool of 1 worker, of 2 workers, and on a 2-worker
   Dask LocalCluster writing shards: wall times, the speed-up 1 -> 2 (target >= 1.8x) and the
   three tables compared bit for bit;
2. the overhead per task: ``--tasks`` no-op tasks and tasks of 20 ms of CPU, one job per task,
   through :func:`fst_ros.compute.run_jobs` on the 2-worker pool and LocalCluster (target
   <= 5 ms); the cost of a shard (write, read) per job;
3. the model: jobs, tasks and bytes moved (pickled job arguments to the workers, results
   back, shards on disk) of the table; the longest job (the critical path); the estimates
   for N workers ``T(N) = max(t_longest, C / N) + ceil(tasks / N) * overhead`` (C the CPU
   seconds of all jobs) at N = 2 (checked against step 1) and 64, and for a 100-design
   ``fst-sweep`` (10 slab lengths x 10 bearing stiffnesses x 3 speeds, half vehicle, its
   default roughness settings) from the reference design's points timed here.

``--quick``: a 3-speed x 4-mu table and 200 tasks (a smoke run for the tests, seconds).
"""
import argparse
import math
import pickle
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from fst_ros.compute import (DaskBackend, PoolBackend, SerialBackend, ShardStore, batch_size,
                             job_key, run_jobs, using)
from fst_ros.roughness import table as rt
from fst_ros.track.params import TrackParams


def _noop(job):
    return job


def _busy(job):
    t_end = time.process_time() + 0.02
    while time.process_time() < t_end:
        pass
    return job


def build(backend, kw, store=None):
    with using(backend, store=store) as ctx:
        t0 = time.perf_counter()
        table = rt.build_roughness_table(TrackParams.reference(), [0.0], **kw)
        wall = time.perf_counter() - t0
    return table, wall, ctx.stats


def same(a, b):
    return all(r.tobytes() == s.tobytes() for r, s in zip(a.rows, b.rows)) and \
        a.pm.tobytes() == b.pm.tobytes()


def overhead(backend, n, func, work):
    """(wall seconds per task, seconds of a worker per task beyond ``work``) of ``n`` tasks of
    one job each: the first is the scheduler's cost of a task (1 / throughput) for no-op
    tasks, the second what a task costs the build."""
    run_jobs(func, list(range(2 * backend.workers)), backend=backend, batch=1)   # warm up
    t0 = time.perf_counter()
    run_jobs(func, list(range(n)), backend=backend, batch=1)
    wall = time.perf_counter() - t0
    return wall / n, wall * backend.workers / n - work


def table_jobs(kw):
    """The jobs of the table (as build_roughness_table makes them): rows and PM rows."""
    from fst_ros.track.cross import offset_differences
    track = TrackParams.reference()
    settings = rt.QuadratureSettings(rtol=rt.DEFAULT_RTOL)
    diffs = tuple(offset_differences(np.array([0.0]))[0].tolist())
    speeds, n_mu, band = kw['speeds'], kw['n_mu'], rt.DEFAULT_BAND
    tops = [int(math.ceil(rt.kappa_max(v, track.L, kw['lambda_min'], kw['f_max'], band)))
            for v in speeds]
    rows = [(track, float(v), l / n_mu, top, diffs, band, settings)
            for v, top in zip(speeds, tops) for l in range(n_mu)]
    f_pm = speeds[0] / kw['lambda_min'] + (2 * band + 2) * speeds[0] / track.L
    pm = [(track, float(f), diffs, band, settings)
          for f in rt.PM_DF * np.arange(int(math.ceil(f_pm / rt.PM_DF)) + 4)]
    return rows, pm


def main():
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--quick', action='store_true', help='a small table and 200 tasks')
    p.add_argument('--tasks', type=int, help='tasks of the overhead test (default 2000)')
    opts = p.parse_args()
    if opts.quick:
        kw = dict(speeds=np.array([20.0, 40.0, 60.0]) / 3.6, n_mu=4, lambda_min=0.5,
                  f_max=60.0)
    else:
        kw = dict(speeds=np.array(rt.DEFAULT_SPEEDS_KMH, dtype=float) / 3.6,
                  n_mu=rt.DEFAULT_N_MU, lambda_min=rt.DEFAULT_LAMBDA_MIN, f_max=rt.DEFAULT_F_MAX)
    n_tasks = opts.tasks or (200 if opts.quick else 2000)
    tmp = Path(tempfile.mkdtemp(prefix='bench_scaleout_'))
    try:
        print('1. the roughness table,', 'quick' if opts.quick else 'reference (one wheelset)')
        pool1, pool2 = PoolBackend(1), PoolBackend(2)
        dask = DaskBackend(local_workers=2)
        store = ShardStore(tmp / 'shards')
        # this machine's speed drifts by up to ~1.7x over minutes (a VM; no steal time shows
        # it): each build is compared with the mean of the 2-worker pool builds around it
        runs = []
        for name, be, st in (('pool 2', pool2, None), ('pool 1', pool1, None),
                             ('pool 2', pool2, None), ('Dask 2', dask, store),
                             ('pool 2', pool2, None)):
            t, w, st_ = build(be, kw, st)
            runs.append((name, t, w))
            print(f'   {name} workers: {w:7.1f} s  ({st_.jobs} jobs, {st_.tasks} tasks; CPU '
                  f'{t.meta["cpu_seconds"]:.0f} s)', flush=True)
        w1 = runs[1][2]
        around1 = (runs[0][2] + runs[2][2]) / 2
        around3 = (runs[2][2] + runs[4][2]) / 2
        print(f'   speed-up 1 -> 2 local workers: {w1 / around1:.2f}x (target >= 1.8)')
        print(f'   Dask LocalCluster (2 workers, writing shards) / local pool (2): '
              f'{runs[3][2] / around3:.2f}')
        t1 = runs[1][1]
        print(f'   bit for bit: every build = the 1-worker one: '
              f'{all(same(t1, r[1]) for r in runs)}')
        C_pool = float(t1.meta['cpu_seconds'])
        print(f'2. overhead per task ({n_tasks} no-op tasks, {max(50, n_tasks // 10)} of 20 ms '
              f'CPU; one job each, 2 workers)')
        for name, be in (('local pool', pool2), ('Dask LocalCluster', dask)):
            o0 = overhead(be, n_tasks, _noop, 0.0)
            o20 = overhead(be, max(50, n_tasks // 10), _busy, 0.02)
            print(f'   {name:18s}: scheduler {1e3 * o0[0]:5.2f} ms per task (target <= 5); a '
                  f'worker\'s time beyond the work: {1e3 * o0[1]:5.2f} ms (no-op), '
                  f'{1e3 * o20[1]:5.2f} ms (20 ms tasks)')
        jobs = list(range(n_tasks))
        t0 = time.perf_counter()
        run_jobs(_noop, jobs, backend=SerialBackend(), store=ShardStore(tmp / 'noop'))
        put = (time.perf_counter() - t0) / n_tasks
        t0 = time.perf_counter()
        run_jobs(_noop, jobs, backend=SerialBackend(), store=ShardStore(tmp / 'noop'))
        get = (time.perf_counter() - t0) / n_tasks
        print(f'   a shard: key + write {1e3 * put:.2f} ms, key + read {1e3 * get:.2f} ms per job')

        print('3. model')
        rows, pm = table_jobs(kw)
        results = [store.get(job_key(f, j))[1]
                   for f, js in ((rt._row_job, rows), (rt._pm_job, pm)) for j in js]
        up = sum(len(pickle.dumps(j)) for j in rows + pm)
        down = sum(len(pickle.dumps(r)) for r in results)
        disk = sum(f.stat().st_size for f in store.root.rglob('*.npz'))
        cpu = np.array([r[3] for r in results])     # each job's CPU seconds (Dask run)
        # scaled to the 1-worker build's CPU (the machine's speed drifts between runs)
        cpu *= C_pool / cpu.sum()
        phases = [cpu[:len(rows)], cpu[len(rows):]]   # two parallel_map calls, one after
        print(f'   {len(rows)} row jobs ({phases[0].sum():.0f} CPU s, longest '
              f'{phases[0].max():.2f} s) then {len(pm)} phase-modification jobs '
              f'({phases[1].sum():.0f} CPU s, longest {phases[1].max():.2f} s); to the workers '
              f'{up / 1e6:.2f} MB, back {down / 1e6:.2f} MB, shards {disk / 1e6:.2f} MB')
        o_sched = overhead(dask, 500, _noop, 0.0)[0]     # the scheduler's serial cost
        o_work = max(overhead(dask, 200, _busy, 0.02)[1], 0.0)

        def T(N):
            """Per phase: the longest job, the work shared by N, or the scheduler's serial
            cost of its tasks, whichever is longest, plus the workers' overhead per task."""
            total = 0.0
            for c in phases:
                tasks = math.ceil(c.size / batch_size(c.size, N))
                total += max(c.max(), c.sum() / N, tasks * o_sched) + \
                    math.ceil(tasks / N) * o_work
            return total
        print(f'   T(N) = sum over the phases of max(longest job, C / N, tasks x '
              f'{1e3 * o_sched:.1f} ms) + ceil(tasks / N) x {1e3 * o_work:.1f} ms')
        print(f'   T(1) = {T(1):.1f} s, T(2) = {T(2):.1f} s predicted; measured {w1:.1f} s '
              f'(pool 1), {around1:.1f} s (pool 2)')
        print(f'   T(64) = {T(64):.1f} s for this table on 64 cores ({C_pool / T(64):.0f}x one '
              f'core; the longest jobs bound it)')
        from fst_ros.design.point import evaluate_point, point_job
        from fst_ros.vehicle.params import VehicleParams
        tps = []
        for kmh in (40.0, 60.0, 80.0):      # fst-sweep's defaults, the reference design
            job = point_job(TrackParams.reference(), VehicleParams.reference(), kmh / 3.6)
            t0 = time.process_time()
            evaluate_point(job)
            tps.append(time.process_time() - t0)
        tp, n_pts = float(np.mean(tps)), 100 * 3
        print(f'   100-design sweep (10 L x 10 k2 x 3 speeds = {n_pts} tasks, {tp:.1f} CPU s '
              f'each here, {max(tps):.1f} s the longest): {n_pts * tp / 60:.1f} min on one '
              f'core, {math.ceil(n_pts / 64) * max(tps) / 60:.1f} min on 64 cores '
              f'({math.ceil(n_pts / 64)} rounds of the longest); {n_pts} shards')
        dask.close()
        pool1.close()
        pool2.close()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == '__main__':
    main()

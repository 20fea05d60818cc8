"""Benchmark of the cross-receptances of the reference car (issue 12).

For one speed, the distinct wheelset offset differences d = a_j - a_k of the reference car
(9 of them: 0, +-2.4, +-10.2, +-12.6, +-15 m) in ONE quadrature pass
(:func:`fst_ros.track.cross.offset_receptances`: shared nodes, node solutions and factorised
unit matrices, closed-form particular part at d != 0) against one
:func:`~fst_ros.track.periodic_fourier.harmonic_receptance` solve per offset (each adaptive
on its own), and against the single wheel's d = 0 alone. One process, one BLAS thread; the
best of ``--rounds`` runs per case; same-run ratios.
"""
import argparse
import time

import numpy as np
from threadpoolctl import threadpool_limits

from fst_ros.track import periodic_fourier as pf
from fst_ros.track.cross import offset_differences, offset_receptances
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.params import TrainParams
from fst_ros.vehicle.train import VehicleModel


def best(f, rounds):
    out = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        res = f()
        out.append(time.perf_counter() - t0)
    return min(out), res


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--S', type=int, default=11)
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--kmh', default='20,40,80,120')
    opts = parser.parse_args()
    track = TrackParams.reference()
    d, _ = offset_differences(VehicleModel.from_params(TrainParams.reference()).offsets)
    print(f'{d.size} offsets {np.round(d, 2).tolist()} m, S = {opts.S}')
    print(f'{"km/h":>5s} {"single d=0":>11s} {"one pass":>10s} {"separate":>10s} '
          f'{"pass/single":>12s} {"separate/pass":>14s} {"nodes single/pass/separate":>28s}')
    with threadpool_limits(limits=1):
        for kmh in (float(x) for x in opts.kmh.split(',')):
            v = kmh / 3.6
            t1, r1 = best(lambda: pf.harmonic_receptance(track, v, opts.S), opts.rounds)
            tp, rp = best(lambda: offset_receptances(track, v, opts.S, d), opts.rounds)
            ts, rs = best(lambda: [pf.harmonic_receptance(track, v, opts.S,
                                                          outputs=[('rail', float(x))])
                                   for x in d], opts.rounds)
            print(f'{kmh:5.0f} {t1 * 1e3:9.1f}ms {tp * 1e3:8.1f}ms {ts * 1e3:8.1f}ms '
                  f'{tp / t1:11.2f}x {ts / tp:13.2f}x '
                  f'{r1.n_nodes:>10d}/{rp.n_nodes}/{sum(r.n_nodes for r in rs)}')


if __name__ == '__main__':
    main()

"""Static parts of the predictor's /diagnostics: the *table* and *performance* statuses of a
:class:`fst_ros.predict.engine.PredictorEngine` (task names; the engine adds its prefix)."""
from __future__ import annotations

import numpy as np

OK = 0


def table_status(engine):
    """The *table* status of ``engine`` (static: built once and kept)."""
    if getattr(engine, '_table_status_cache', None) is None:   # static: build it once
        engine._table_status_cache = _build_table_status(engine)
    return engine._table_status_cache


def _build_table_status(engine):
    """(task, level, message, values) of the engine's table."""
    t = engine.table
    values = [('digest', t.digest()), ('path', engine.table_path), ('S', str(t.S)),
              ('speeds', str(t.speeds.size)),
              ('max_speed_kmh', f'{t.max_speed * 3.6:.2f}'),
              ('truncation_error_W', f'{t.truncation_errors.max():.2e}'),
              ('interpolation_error_W', f'{t.interpolation_error:.2e}'),
              ('track_digest', t.track.digest()), ('vehicle_digest', t.vehicle.digest())]
    if engine.train:
        values += [('kind', 'train'), ('wheelsets', str(t.n_wheelsets)),
                   ('offsets_m', ' '.join(f'{d:g}' for d in t.model.offsets))]
    return ('table', OK, t.describe(), values)


def performance_status(engine):
    """The *performance* status of ``engine``: solve latency, solves, factorisations."""
    st = engine.solver.state
    if engine.latencies:
        lat = np.array(engine.latencies)
        med, p99 = f'{np.median(lat) * 1e6:.1f}', f'{np.percentile(lat, 99) * 1e6:.1f}'
    else:                                   # offline replay: nothing measured
        med = p99 = 'n/a'
    values = [('latency_median_us', med), ('latency_p99_us', p99),
              ('solves', str(st.n_solves)), ('factorisations', str(st.n_factorisations))]
    return ('performance', OK, 'solve latency', values)

"""The statuses of the predictor's /diagnostics: *inputs*, *prediction*, *wheelset <j>*,
*table* and *performance* of a :class:`fst_ros.predict.engine.PredictorEngine`, each as
(task, level, message, [(key, value), ...]); the engine adds its prefix to the task and
starts a new window after them (:meth:`PredictorEngine.diagnostics`)."""
from __future__ import annotations

import numpy as np

from fst_ros.predict.roughness import parts_text

OK, WARN, ERROR = 0, 1, 2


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


def input_status(engine, now):
    """Level from this window's counts (one glitch warns once, then the status recovers);
    the values carry the run totals."""
    sp, po = engine.speed_in, engine.position_in
    problems, level = [], OK
    for mon in (sp, po):
        w = mon.window
        if mon.totals['messages'] == 0:
            problems.append(f'no {mon.name} received yet')
            level = max(level, WARN)
        elif mon.age(now) > engine.config.stale_timeout_s:
            # ERROR, not STALE: for diagnostic tools STALE means "the publisher of
            # this status is gone", while this node is alive and reports it
            problems.append(f'{mon.name} stale ({mon.age(now):.2f} s)')
            level = max(level, ERROR)
        for key, text in (
                ('wrong_frame', f'{mon.name} message(s) in frame {mon.last_wrong_frame!r} '
                                f'(expected {engine.config.track_frame!r}) rejected'),
                ('invalid', f'invalid {mon.name} message(s) (NaN/inf/absurd value, bad '
                            f'stamp field or undecodable)'),
                ('out_of_order', f'out-of-order {mon.name} stamp(s)'),
                ('bad_stamp', f'{mon.name} stamp(s) far from the node clock or behind the '
                              f'previous ones, not used for timing'),
                ('reanchored', f'{mon.name} stamp re-anchoring(s): the source clock '
                               f'jumped'),
                ('gaps', f'gap(s) in the {mon.name} samples')):
            if w[key]:
                problems.append(f'{w[key]} {text}')
                level = max(level, WARN)
        lost = w['lost'] / max(1, w['lost'] + w['messages'])
        if w['lost'] and lost >= engine.config.loss_warn_fraction:
            problems.append(f'{w["lost"]} {mon.name} sample(s) missing from the stamp '
                            f'sequence ({100 * lost:.1f} %): suspected loss in transport or '
                            f'in the best-effort input queue; input_reliability:=reliable '
                            f'loses none')
            level = max(level, WARN)
    for key, text in (('jumps', 'position jump(s)'), ('backwards', 'backward step(s)'),
                      ('stale_speed', 'prediction(s) with a stale speed'),
                      ('no_speed', 'position(s) before any speed'),
                      ('reorder_timeouts', 'position(s) released after reorder_timeout_s '
                                           'without a speed stamped at or after them (a '
                                           'later speed could have changed them)')):
        if engine.window[key]:
            problems.append(f'{engine.window[key]} {text}')
            level = max(level, WARN)
    if engine.window['clock_resets']:
        problems.append(f'the node clock jumped by {engine.last_clock_jump_s:.3f} s: inputs '
                        f'reset')
        level = max(level, WARN)
    values = [('speed_rate_hz', f'{sp.rate(now):.2f}'),
              ('position_rate_hz', f'{po.rate(now):.2f}'),
              ('speed_stamp_rate_hz', f'{sp.stamp_rate():.2f}'),
              ('position_stamp_rate_hz', f'{po.stamp_rate():.2f}'),
              ('speed_age_s', f'{sp.age(now):.3f}'), ('position_age_s', f'{po.age(now):.3f}'),
              ('speed_messages', str(sp.totals['messages'])),
              ('position_messages', str(po.totals['messages']))]
    for key in ('invalid', 'out_of_order', 'wrong_frame', 'bad_stamp', 'reanchored',
                'lost', 'gaps'):
        values += [(f'{key}_speed', str(sp.totals[key])),
                   (f'{key}_position', str(po.totals[key]))]
    values += [('position_jumps', str(engine.totals['jumps'])),
               ('backward_steps', str(engine.totals['backwards'])),
               ('stale_speed_predictions', str(engine.totals['stale_speed'])),
               ('clock_resets', str(engine.totals['clock_resets'])),
               ('reorder_timeouts', str(engine.totals['reorder_timeouts'])),
               ('positions_held', str(len(engine.held))),
               ('reorder_wait_p99_ms', f'{np.percentile(engine.reorder_waits, 99) / 1e6:.1f}'
                if engine.reorder_waits else 'n/a')]
    return ('inputs', level, '; '.join(problems) or 'inputs OK', values)

def prediction_status(engine):
    out, w = engine.last_output, engine.window
    level, notes = OK, []
    if w['loss_of_contact']:
        level = ERROR
        notes.append('predicted loss of contact (force <= 0 on this slab): the linear '
                     'contact model is invalid there')
    if w['clamped']:
        level = max(level, WARN)
        notes.append(f'speed beyond the table ({engine.table.max_speed * 3.6:.1f} km/h): '
                     f'solved at the table maximum')
    if w['not_quasi_steady']:
        level = max(level, WARN)
        notes.append('accelerating or braking too fast for the quasi-steady prediction '
                     f'(estimated error above {engine.config.solver.quasi_steady_tol:g} W)')
    if w['off_slab'] and engine.train:
        notes.append('wheelset(s) outside floating-slab sections: their static load '
                     'published, no rail displacement')
    elif w['off_slab']:
        notes.append('outside floating-slab sections: static wheel load published, no '
                     'rail displacement')
    if w.get('mixed_joints'):
        level = max(level, WARN)
        notes.append('wheelsets on sections with slab joints out of phase: predicted with '
                     'the slab phase of the section holding most wheelsets')
    if w['absurd']:
        level = max(level, ERROR)
        notes.append(f'{w["absurd"]} absurd speed(s) rejected')
    if w['reversed']:
        notes.append('travelling towards decreasing chainage (slab phase mirrored)')
    values = [('outputs', str(engine.totals['outputs']))]
    if out is not None:
        values += [('speed_kmh', f'{out.speed * 3.6:.3f}'),
                   ('contact_force_N', f'{out.force:.1f}'),
                   ('dmf', f'{out.force / engine.weight:.5f}'),
                   ('rail_displacement_mm', f'{out.rail_displacement * 1e3:.4f}'),
                   ('slab_phase_m', f'{out.phase:.3f}'),
                   ('quasi_steady_error_W', f'{out.quasi_steady_error:.2e}'),
                   ('section', out.section or 'none (not floating slab)'),
                   ('parts', parts_text(out, engine.roughness))]
    values += [(k, str(engine.totals[k])) for k in ('clamped', 'loss_of_contact',
                                                   'off_slab', 'not_quasi_steady',
                                                   'absurd')]
    if engine.train:
        ref = out.wheelsets.reference_section if out is not None else ''
        values += [('mixed_joints', str(engine.totals['mixed_joints'])),
                   ('wheelsets', str(engine.model.n_wheelsets)),
                   ('reference_section', ref or 'none')]
    return ('prediction', level, '; '.join(notes) or 'prediction OK',
            values)

def wheelset_status(engine, j):
    """Status of wheelset j + 1 of a train: its force, DMF against its own static load,
    minimum force over the slab, loss of contact (ERROR), rail displacement, section."""
    out, W = engine.last_output, float(engine.static_loads[j])
    level, notes = OK, []
    if engine.ws_window['loss_of_contact'][j]:
        level = ERROR
        notes.append('predicted loss of contact (minimum force over the slab <= 0): the '
                     'linear contact model is invalid there')
    if engine.ws_window['off_slab'][j]:
        notes.append('outside floating-slab sections: static load published, no rail '
                     'displacement')
    values = [('static_load_N', f'{W:.1f}')]
    if out is not None:
        ws = out.wheelsets
        values += [('chainage_m', f'{ws.chainages[j]:.3f}'),
                   ('contact_force_N', f'{ws.forces[j]:.1f}'),
                   ('dmf', f'{ws.forces[j] / W:.5f}'),
                   ('min_force_N', f'{ws.min_forces[j]:.1f}'),
                   ('rail_displacement_mm', f'{ws.rail_displacements[j] * 1e3:.4f}'),
                   ('section', ws.sections[j] or 'none (not floating slab)')]
    values += [(k, str(int(engine.ws_totals[k][j]))) for k in ('loss_of_contact',
                                                             'off_slab')]
    return (f'wheelset {j + 1}', level,
            '; '.join(notes) or 'wheelset OK', values)

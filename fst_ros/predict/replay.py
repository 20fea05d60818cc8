"""Replay a recorded bag through the predictor: ``fst-replay BAG --out OUTBAG`` (or ``--rate``).

Offline (default): the bag's messages are fed in log-time order (= the order the node would
have received them, with the bag's receive times as the node clock) into the same
:class:`~fst_ros.predict.engine.PredictorEngine` with the same parameters as the live node, as
fast as the machine allows, with a progress bar. The output bag (rosbag2 MCAP) holds the
input topics as recorded (with their recorded offered QoS and type hash),
``/contact_force`` and ``/rail_displacement`` (the bytes the node would publish, logged at
the input's receive time; with a ``train_file`` also ``/wheelset_<j>/contact_force`` and
``/wheelset_<j>/rail_displacement`` of every wheelset; with ``invert.enabled``
``/invert/slab_forces``, ``/invert/total_force`` and ``/invert/slab_forces_relative``
whenever a slab is loaded) and
``/diagnostics`` every ``diagnostics_period_s`` of bag time; the outputs carry the QoS the
node publishes with and the installed type's hash. A summary (JSON + text; per wheelset too
for a train, and the invert's range) and a PNG plot against chainage are written next to
it.

Real time (``--rate R``): publishes ``/clock`` and the recorded topics over DDS like ``ros2 bag
play --clock``, R times faster than recorded, to drive a live node running with
``use_sim_time:=true`` (see :mod:`fst_ros.ros.player`).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from fst_ros.msgs import payloads as m
from fst_ros.msgs import topics as msg_topics
from fst_ros.bag import BagError, BagReader, bag_writer, type_description_hash
from fst_ros.bag.common import RIHS01_RE
from fst_ros.predict.engine import PredictorEngine, engine_config
from fst_ros.predict.invert import PARTS as INVERT_PARTS
from fst_ros.predict.invert import check_invert, load_invert
from fst_ros.predict.parameters import check_output_directory, load_table, physical
from fst_ros.predict.roughness import check_profiles, load_roughness

#: the input topics read in each input_mode, {bag topic: (engine input kind, type)}
INPUT_TOPICS = {mode: {t.absolute: (kind, t.type)
                       for kind, t in msg_topics.input_topics(mode).items()}
                for mode in msg_topics.INPUT_MODES}
#: the node's outputs, {bag topic: type}
OUTPUTS = {t.absolute: t.type for t in msg_topics.output_topics().values()}
FORCE_TOPIC = msg_topics.TOPICS['force'].absolute
DISPLACEMENT_TOPIC = msg_topics.TOPICS['displacement'].absolute
DIAGNOSTICS_TOPIC = msg_topics.TOPICS['diagnostics'].absolute
SLAB_FORCES_TOPIC = msg_topics.INVERT_TOPICS['invert/slab_forces'].absolute
TOTAL_FORCE_TOPIC = msg_topics.INVERT_TOPICS['invert/total_force'].absolute
RELATIVE_SLABS_TOPIC = msg_topics.INVERT_TOPICS['invert/slab_forces_relative'].absolute


@dataclass
class ReplayResult:
    """What a replay produced: the predictions (arrays) and the engine's counters."""

    stamps: list = field(default_factory=list)      #: ns
    chainage: list = field(default_factory=list)    #: m
    speed: list = field(default_factory=list)       #: m/s
    force: list = field(default_factory=list)       #: N, compressive +
    rail: list = field(default_factory=list)        #: m, downward + (NaN off slab)
    section: list = field(default_factory=list)
    flags: list = field(default_factory=list)
    inputs: dict = field(default_factory=dict)      #: messages read per topic
    totals: dict = field(default_factory=dict)      #: engine counters
    monitors: dict = field(default_factory=dict)    #: input monitor counters
    warnings: list = field(default_factory=list)
    weight: float = math.nan
    seconds: float = math.nan                       #: wall time of the loop and the bag's finish
    bag_seconds: float = math.nan                   #: recorded duration of the inputs
    #: a train: wheelset names and static loads (N), and per output one array (n_w,) each
    #: of the wheelsets' forces (N), rail displacements (m, NaN off slab), chainages (m)
    #: and a tuple of their section names; empty for the half vehicle
    wheelset_names: tuple = ()
    static_loads: list = field(default_factory=list)
    wheelset_force: list = field(default_factory=list)
    wheelset_rail: list = field(default_factory=list)
    wheelset_chainage: list = field(default_factory=list)
    wheelset_section: list = field(default_factory=list)
    #: per output: the roughness part included (N; (n_w,) for a train, zeros where none)
    #: and its section name(s) ('' none)
    roughness_force: list = field(default_factory=list)
    roughness_section: list = field(default_factory=list)
    #: the force on the invert: per output with loaded slabs, (chainage of wheelset 1 m,
    #: total N, largest slab force N, number of loaded slabs); down on the invert +
    invert: list = field(default_factory=list)

    def arrays(self):
        """The prediction lists as numpy arrays (dict)."""
        return {k: np.asarray(getattr(self, k)) for k in ('stamps', 'chainage', 'speed',
                                                           'force', 'rail', 'flags')}


def replay(bag, out, params, *, progress=None, log=print):
    """Replay ``bag`` into the output bag ``out`` with node parameters ``params``.

    ``params`` are the values of :func:`fst_ros.predict.parameters.resolve_parameters`.
    Returns a :class:`ReplayResult`.
    ``progress(done, total)`` reports messages processed. Raises BagError for an unreadable
    bag or one without the input topics, ParameterError for bad parameters or an unusable
    ``table_file`` or ``out``.
    """
    track, vehicle = physical(params)
    config = engine_config(params)           # a bad layout fails before the table is built
    check_profiles(params, config.layout)
    check_invert(params)
    reader = BagReader(bag)
    mode = params['input_mode']
    wanted = INPUT_TOPICS[mode]
    topics = {t.name: t for t in reader.topics()}
    missing = [t for t in wanted if t not in topics]
    if missing:
        raise BagError(f'{bag}: no {", ".join(missing)} topic for input_mode={mode} (the bag '
                       f'has {sorted(topics)})')
    for name, (_, typ) in wanted.items():
        if topics[name].type != typ:
            raise BagError(f'{bag}: topic {name} has type {topics[name].type}, expected {typ}')
    check_output_directory(out, 'output bag')
    table, table_path = load_table(params, track, vehicle, log=log, warn=log)
    roughness = load_roughness(params, config.layout, table, log=log)
    invert = load_invert(params, table, log=log)
    engine = PredictorEngine(table, config, table_path=table_path, roughness=roughness,
                             invert=invert)
    result = ReplayResult(weight=engine.weight, warnings=list(reader.warnings))
    outputs = dict(OUTPUTS)
    if engine.train:
        result.wheelset_names = table.model.names
        result.static_loads = table.model.static_loads.tolist()
        per = msg_topics.wheelset_topics(table.n_wheelsets)
        outputs.update({t.absolute: t.type for t in per.values()})
        wheelset_topics = [(per[f'wheelset_{j}/force'].absolute,
                            per[f'wheelset_{j}/displacement'].absolute)
                           for j in range(1, table.n_wheelsets + 1)]
    if invert.state == 'on':
        outputs.update({t.absolute: t.type for t in msg_topics.INVERT_TOPICS.values()})
    frame = params['track_frame']
    period = int(params['diagnostics_period_s'] * 1e9)
    # as the node under its default name: hardware_id, else the node's fully qualified name
    hardware_id = params.get('hardware_id') or engine.status_prefix
    total = sum(topics[t].message_count for t in wanted)
    writer = bag_writer(out, flush_period_s=None)     # in a child process on >1 CPU
    try:
        hashes = reader.type_hashes()
        for name in wanted:                   # as recorded: offered QoS and type hash
            type_hash = hashes.get(name, '')
            if type_hash and not RIHS01_RE.fullmatch(type_hash):
                result.warnings.append(f'{name}: recorded type hash {type_hash[:80]!r} is not '
                                       f'RIHS01_<64 hex>; not copied')
                type_hash = ''
            writer.add_topic(name, wanted[name][1], topics[name].offered_qos_profiles,
                             type_hash)
        for name, typ in outputs.items():
            writer.add_topic(name, typ, msg_topics.as_offered(msg_topics.OUTPUT_QOS),
                             type_description_hash(typ))
        def emit(outs, log_time):
            """Write the outputs released at log_time (ns) as the node publishes them."""
            for out_pred in outs:
                force, disp = m.output_payloads(out_pred, frame)
                writer.write(FORCE_TOPIC, force, log_time)
                writer.write(DISPLACEMENT_TOPIC, disp, log_time)
                for (t_f, t_d), (f, d) in zip(wheelset_topics if engine.train else (),
                                              m.wheelset_payloads(out_pred, frame)):
                    writer.write(t_f, f, log_time)
                    writer.write(t_d, d, log_time)
                slabs = m.invert_payloads(out_pred, frame)
                if slabs is not None:
                    writer.write(SLAB_FORCES_TOPIC, slabs[0], log_time)
                    writer.write(TOTAL_FORCE_TOPIC, slabs[1], log_time)
                    writer.write(RELATIVE_SLABS_TOPIC, m.invert_relative_payload(out_pred, frame),
                                 log_time)
                _collect(result, out_pred)

        next_diag = None
        done = 0
        first = last = None
        t_start = time.perf_counter()
        for msg in reader.messages(list(wanted)):
            recv = msg.log_time_ns
            if next_diag is None:
                next_diag = recv + period
                first = recv
            last = recv
            while recv >= next_diag:      # the node's diagnostics timer, in bag time
                emit(engine.flush(next_diag), next_diag)    # and its reorder timer
                _diagnostics(writer, engine, next_diag, hardware_id)
                next_diag += period
            writer.write(msg.topic, msg.data, recv, msg.publish_time_ns)
            emit(engine.feed(wanted[msg.topic][0], msg.data, recv), recv)
            result.inputs[msg.topic] = result.inputs.get(msg.topic, 0) + 1
            done += 1
            if progress and (done % 500 == 0 or done == total):
                progress(done, total)
        if last is not None:          # the end of the bag: what the node's timer releases
            end = last + int(config.reorder_timeout_s * 1e9)
            emit(engine.flush(end) + engine.flush(None), end)
        if next_diag is not None:
            _diagnostics(writer, engine, next_diag, hardware_id)
        result.bag_seconds = (last - first) / 1e9 if first is not None else 0.0
    finally:
        writer.close()
    result.seconds = time.perf_counter() - t_start       # the loop and finishing the bag
    result.totals = dict(engine.totals)
    result.monitors = {mon.name: dict(mon.totals) for mon in (engine.speed_in,
                                                               engine.position_in)}
    return result


def _diagnostics(writer, engine, now, hardware_id):
    data = m.diagnostics_payload(engine.diagnostics(now), now, hardware_id)
    writer.write(DIAGNOSTICS_TOPIC, data, now)


def _collect(result, out):
    result.stamps.append(out.stamp)
    result.chainage.append(out.chainage)
    result.speed.append(out.speed)
    result.force.append(out.force)
    result.rail.append(out.rail_displacement)
    result.section.append(out.section)
    result.flags.append(out.flags)
    result.roughness_section.append(out.roughness_section)
    if out.invert is not None:
        inv = out.invert
        result.invert.append((out.chainage, inv.total, float(inv.forces.max()),
                              len(inv.names)))
    ws = out.wheelsets
    if ws is not None:
        result.roughness_force.append(ws.roughness_forces if ws.roughness_forces is not None
                                      else np.zeros(len(ws.forces)))
    else:
        result.roughness_force.append(out.roughness_force)
    if ws is not None:
        result.wheelset_force.append(ws.forces)
        result.wheelset_rail.append(ws.rail_displacements)
        result.wheelset_chainage.append(ws.chainages)
        result.wheelset_section.append(ws.sections)


# ---------------------------------------------------------------------------------------------
# summary and plot


def summarize(result):
    """Dict summary: overall and per-section force extremes, DMF, displacement, speed."""
    a = result.arrays()
    W = result.weight
    sections = {}
    for name in dict.fromkeys(result.section):
        sel = np.array([s == name for s in result.section])
        key = name or 'not floating slab'
        f, y, x, v = a['force'][sel], a['rail'][sel], a['chainage'][sel], a['speed'][sel]
        entry = dict(outputs=int(sel.sum()), chainage_m=[float(x.min()), float(x.max())],
                     speed_kmh=[float(np.abs(v).min() * 3.6), float(np.abs(v).max() * 3.6)],
                     force_max_N=float(f.max()), force_min_N=float(f.min()),
                     dmf_max=float(f.max() / W), dmf_min=float(f.min() / W))
        if np.isfinite(y).any():
            entry['rail_displacement_max_mm'] = float(np.nanmax(y) * 1e3)
            entry['rail_displacement_min_mm'] = float(np.nanmin(y) * 1e3)
        if not result.wheelset_names:
            entry.update(_roughness_stats(result, sel, 0))
        sections[key] = entry
    on = np.isfinite(a['rail'])
    overall = dict(outputs=int(a['force'].size), inputs=result.inputs, weight_N=W)
    if on.any():
        overall.update(force_max_N=float(a['force'][on].max()),
                       force_min_N=float(a['force'][on].min()),
                       dmf_max=float(a['force'][on].max() / W),
                       dmf_min=float(a['force'][on].min() / W),
                       rail_displacement_max_mm=float(a['rail'][on].max() * 1e3),
                       max_speed_kmh=float(np.abs(a['speed']).max() * 3.6))
    out = dict(overall=overall, sections=sections, diagnostics=result.totals,
               inputs=result.monitors, bag_warnings=result.warnings)
    if result.wheelset_names:
        out['wheelsets'] = _wheelset_summary(result)
    if result.invert:
        x, total, slab, n = np.asarray(result.invert).T
        out['invert'] = dict(outputs=int(x.size), total_force_max_N=float(total.max()),
                             total_force_min_N=float(total.min()),
                             slab_force_max_N=float(slab.max()),
                             loaded_slabs_max=int(n.max()), parts=INVERT_PARTS)
    return out


def _roughness_stats(result, sel, j):
    """roughness_rms_N (the roughness part of wheelset j over the outputs ``sel`` that include
    it; 0 if none) and roughness_included (their section names, ', ' joined; 'none')."""
    if not result.roughness_section:
        return dict(roughness_rms_N=0.0, roughness_included='none')
    part = np.asarray(result.roughness_force, dtype=float).reshape(len(sel), -1)[:, j]
    inc = sel & np.array([bool(s) for s in result.roughness_section]) & (part != 0.0)
    names = dict.fromkeys(n for n, i in zip(result.roughness_section, inc) if i)
    return dict(roughness_rms_N=float(np.sqrt(np.mean(part[inc] ** 2))) if inc.any() else 0.0,
                roughness_included=', '.join(names) or 'none')


def _wheelset_summary(result):
    """{wheelset name: statistics over its outputs on floating slab} of a train replay."""
    F = np.asarray(result.wheelset_force).reshape(-1, len(result.wheelset_names))
    Y = np.asarray(result.wheelset_rail).reshape(F.shape)
    stats = {}
    for j, name in enumerate(result.wheelset_names):
        W = float(result.static_loads[j])
        on = np.isfinite(Y[:, j])
        entry = dict(static_load_N=W, outputs_on_slab=int(on.sum()))
        if on.any():
            f = F[on, j]
            entry.update(force_max_N=float(f.max()), force_min_N=float(f.min()),
                         dmf_max=float(f.max() / W), dmf_min=float(f.min() / W),
                         rail_displacement_max_mm=float(Y[on, j].max() * 1e3))
        entry.update(_roughness_stats(result, on, j))
        stats[name] = entry
    return stats


def summary_text(summary):
    """A short human-readable rendering of :func:`summarize`'s dict."""
    o = summary['overall']
    lines = [f'outputs: {o["outputs"]} (inputs {o["inputs"]}); static wheel load '
             f'{o["weight_N"] / 1e3:.2f} kN']
    if 'dmf_max' in o:
        lines.append(f'on floating slab: contact force {o["force_min_N"] / 1e3:.2f} .. '
                     f'{o["force_max_N"] / 1e3:.2f} kN, DMF {o["dmf_min"]:.4f} .. '
                     f'{o["dmf_max"]:.4f}, max rail displacement '
                     f'{o["rail_displacement_max_mm"]:.3f} mm, max speed '
                     f'{o["max_speed_kmh"]:.1f} km/h')
    for name, s in summary['sections'].items():
        extra = (f', rail {s["rail_displacement_min_mm"]:.3f} .. '
                 f'{s["rail_displacement_max_mm"]:.3f} mm' if 'rail_displacement_max_mm' in s
                 else '')
        if s.get('roughness_included', 'none') != 'none':
            extra += (f', roughness {s["roughness_rms_N"] / 1e3:.2f} kN rms '
                      f'({s["roughness_included"]})')
        lines.append(f'  {name}: {s["outputs"]} outputs, chainage {s["chainage_m"][0]:.0f} .. '
                     f'{s["chainage_m"][1]:.0f} m, {s["speed_kmh"][0]:.1f} .. '
                     f'{s["speed_kmh"][1]:.1f} km/h, DMF {s["dmf_min"]:.4f} .. '
                     f'{s["dmf_max"]:.4f}{extra}')
    for name, w in summary.get('wheelsets', {}).items():
        text = (f'DMF {w["dmf_min"]:.4f} .. {w["dmf_max"]:.4f}, force '
                f'{w["force_min_N"] / 1e3:.2f} .. {w["force_max_N"] / 1e3:.2f} kN, max rail '
                f'{w["rail_displacement_max_mm"]:.3f} mm' if 'dmf_max' in w
                else 'never on floating slab')
        if w.get('roughness_included', 'none') != 'none':
            text += (f', roughness {w["roughness_rms_N"] / 1e3:.2f} kN rms '
                     f'({w["roughness_included"]})')
        lines.append(f'  {name} (static {w["static_load_N"] / 1e3:.2f} kN, '
                     f'{w["outputs_on_slab"]} outputs on slab): {text}')
    inv = summary.get('invert')
    if inv:
        lines.append(f'invert: {inv["outputs"]} outputs, total force on the loaded slabs '
                     f'{inv["total_force_min_N"] / 1e3:.2f} .. '
                     f'{inv["total_force_max_N"] / 1e3:.2f} kN, largest slab force '
                     f'{inv["slab_force_max_N"] / 1e3:.2f} kN, up to '
                     f'{inv["loaded_slabs_max"]} loaded slabs ({inv["parts"]})')
    d = summary['diagnostics']
    issues = {k: v for k, v in d.items() if v and k != 'outputs'}
    lines.append(f'diagnostics: {issues or "none"}; inputs {summary["inputs"]}')
    if summary['bag_warnings']:
        lines.append(f'bag warnings: {summary["bag_warnings"]}')
    return '\n'.join(lines)


def plot(result, path, title):
    """PNG of speed, contact force and rail displacement against chainage; returns path."""
    from fst_ros.outputs import pyplot
    plt = pyplot()
    a = result.arrays()
    fig, ax = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    x = a['chainage']
    ax[0].plot(x, np.abs(a['speed']) * 3.6, lw=0.8)
    ax[0].set_ylabel('speed [km/h]')
    if result.wheelset_names:          # a train: every wheelset at its own chainage
        X = np.asarray(result.wheelset_chainage).reshape(x.size, -1)
        F = np.asarray(result.wheelset_force).reshape(X.shape)
        Y = np.asarray(result.wheelset_rail).reshape(X.shape)
        for j, name in enumerate(result.wheelset_names):
            ax[1].plot(X[:, j], F[:, j] / 1e3, lw=0.5, label=name)
            ax[2].plot(X[:, j], Y[:, j] * 1e3, lw=0.5, label=name)
        ax[1].axhline(result.weight / 1e3, color='k', lw=0.6, ls='--', label='static load')
        ax[2].legend(loc='upper right', fontsize=7, ncol=4)
    else:
        ax[1].plot(x, a['force'] / 1e3, lw=0.5)
        ax[1].axhline(result.weight / 1e3, color='k', lw=0.6, ls='--', label='(M1+M2) g')
        ax[2].plot(x, a['rail'] * 1e3, lw=0.5, color='C2')
    ax[1].set_ylabel('contact force [kN]')
    ax[1].legend(loc='upper right', fontsize=8)
    ax[2].set_ylabel('rail displacement\nunder wheel [mm, down +]')
    ax[2].invert_yaxis()
    ax[2].set_xlabel('chainage [m]')
    secs = {}
    for xi, s in zip(x, result.section):
        if s:
            lo, hi = secs.get(s, (xi, xi))
            secs[s] = (min(lo, xi), max(hi, xi))
    for name, (lo, hi) in secs.items():
        for axis in ax:
            axis.axvspan(lo, hi, color='0.92', zorder=0)
        ax[0].text(0.5 * (lo + hi), ax[0].get_ylim()[1], name, ha='center', va='top',
                   fontsize=8, color='0.4')
    for axis in ax:
        axis.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path

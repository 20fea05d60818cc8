"""Regenerate msg_docs/parameters.md from fst_ros.predict.parameters (run after changing them)."""
from pathlib import Path

from fst_ros.predict.parameters import node_parameters, physical_parameters
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.params import VehicleParams

HEADER = '''# Parameters of the predictor node (`fst_predictor`)

All parameters are read-only after start-up (set them with `--ros-args -p name:=value` or
`--params-file`). Defaults of the node parameters are in `config/predictor.yaml` (a ROS 2
parameters file); the physical `track.*` and `vehicle.*` parameters default to the values
in `track_file` / `vehicle_file` (`config/track_reference.yaml`,
`config/vehicle_reference.yaml`) and override them when given.

**Validation.** The node and `fst-replay` check every parameter through one validator
(`fst_ros.predict.parameters.validate_parameters`) with the same one-line messages, and stop
with exit code 2 on: an unknown name (with the closest known name as a hint; rclpy's own
`use_sim_time`, `start_type_description_service` and `qos_overrides.*` are left to rclpy), a
wrong type (an integer literal such as `320` is accepted for a double parameter; `2.5` is not
an integer), a value out of range or not one of the choices, an unreadable track, vehicle or
layout file, a `record_bag` that exists and is not an empty directory, or cannot be created.
`use_sim_time` cannot be switched at runtime (the node refuses the change: without `/clock`
its timers and `/diagnostics` would stop).

**Tables.** With `table_file` set, that file is used as it is: a missing, unreadable,
truncated, corrupt, pickled, older-format or mismatched file (built for other track or
vehicle parameters) is refused with exit code 2 and a one-line reason, and never rebuilt
or overwritten: build it with `fst-precompute --out FILE` (same `track_file` /
`vehicle_file`), or leave `table_file` empty. The `table_*` build settings do not apply to
such a file. With `table_file` empty, the table comes from the cache (`$FST_ROS_CACHE`, else
`~/.cache/fst_ros/tables`), keyed by the parameters, the build settings, the quadrature
settings and the fst_ros version; a missing or unusable cached table is built there (with
progress in the log) before the node subscribes to its inputs.
'''
FOOTER = '''
## Layout file (`layout_file`)

```yaml
sections:            # floating-slab sections, chainage in m
  - name: FST-1
    start_m: 450.0
    end_m: 1150.0
    joint_m: 450.0    # chainage of one slab joint in the section (default start_m)
```

Outside every section the node publishes the static wheel load (M1 + M2) g, a NaN rail
displacement, and says so in `/diagnostics`. Without a layout file the whole line is
floating slab with a joint at `joint_chainage_m`.
'''


def fmt(v):
    """Markdown rendering of a default value."""
    if isinstance(v, str):
        return '`""`' if v == '' else f'`{v}`'
    return f'`{v:g}`' if isinstance(v, float) else f'`{v}`'


def main():
    out = [HEADER, '## Node parameters', '', '| name | default | unit | meaning |',
           '|---|---|---|---|']
    for r in node_parameters():
        extra = f' One of: {", ".join(f"`{c}`" for c in r.choices)}.' if r.choices else ''
        rng = f' Range [{r.lower:g}, {r.upper:g}].' if r.lower is not None else ''
        out.append(f'| `{r.name}` | {fmt(r.default)} | {r.unit or "-"} | {r.description}.'
                   f'{extra}{rng} |')
    out += ['', '## Physical parameters', '', '| name | default | unit | meaning |',
            '|---|---|---|---|']
    for name, value, unit, doc in physical_parameters(TrackParams.reference(),
                                                      VehicleParams.reference()):
        out.append(f'| `{name}` | {fmt(value)} | {unit or "-"} | {doc} |')
    Path(__file__).resolve().parents[1].joinpath('msg_docs', 'parameters.md').write_text(
        '\n'.join(out) + '\n' + FOOTER)


if __name__ == '__main__':
    main()

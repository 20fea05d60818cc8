"""Regenerate msg_docs/parameters.md from fst_ros.ros.parameters (run after changing them)."""
from pathlib import Path

from fst_ros.ros.parameters import node_parameters, physical_parameters
from fst_ros.track.params import TrackParams
from fst_ros.vehicle.params import VehicleParams

HEADER = '''# Parameters of the predictor node (`fst_predictor`)

All parameters are read-only after start-up (set them with `--ros-args -p name:=value` or
`--params-file`). Defaults of the node parameters are in `config/predictor.yaml` (a ROS 2
parameters file); the physical `track.*` and `vehicle.*` parameters default to the values
in `track_file` / `vehicle_file` (`config/track_reference.yaml`,
`config/vehicle_reference.yaml`) and override them when given. A table built for other
physical parameters is refused and rebuilt (with progress in the log).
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

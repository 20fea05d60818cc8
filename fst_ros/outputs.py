"""Small helpers shared by the command-line tools: output directories, CSV, plots, progress."""
from __future__ import annotations

import csv
from pathlib import Path

from fst_ros.paramset import ParameterError


def out_dir(path):
    """Create (if needed) and return the output directory as a Path.

    Raises ParameterError (one line) when it cannot be created or written, so that a CLI
    refuses a bad ``--out`` before its computation rather than losing it afterwards.
    """
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / '.fst_ros_write_probe'
        probe.write_bytes(b'')
        probe.unlink()
    except OSError as exc:
        raise ParameterError(f'{path}: cannot write there ({exc.strerror or exc})') from None
    return path


SUMMARY_FILES = ('summary.json', 'summary.txt')


def run_dir(path):
    """The output directory of a run (:func:`out_dir`) with an earlier run's summary removed:
    a directory without ``summary.json`` holds an unfinished run. ValueError (one line) when
    ``path`` is a file."""
    if Path(path).is_file():
        raise ValueError(f'--out {path}: is a file, not a directory')
    out = out_dir(path)
    for name in SUMMARY_FILES:
        (out / name).unlink(missing_ok=True)
    return out


def write_summary(out, summary, text):
    """Write ``summary.txt`` (``text``) and ``summary.json`` (``summary``), last of a run."""
    import json
    (out / 'summary.txt').write_text(text)
    (out / 'summary.json').write_text(json.dumps(summary, indent=2))


def write_csv(path, header, rows, digits=9):
    """Write rows (iterables of numbers/strings) under a header line; returns the path.

    Floats are written with ``digits`` significant digits (17: full double precision)."""
    path = Path(path)
    with path.open('w', newline='') as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        for row in rows:
            writer.writerow([f'{v:.{digits}g}' if isinstance(v, float) else v for v in row])
    return path


def pyplot():
    """matplotlib.pyplot on the non-interactive Agg backend (PNG output, no display)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def progress_bar(total, desc, disable=False):
    """A tqdm progress bar on stderr (disabled when not wanted)."""
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, unit='case', disable=disable, leave=False)

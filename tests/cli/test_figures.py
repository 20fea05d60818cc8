"""fst-track-figures writes the paper's figures 2 and 4 as CSV + PNG with the right physics."""
import csv

import numpy as np
import pytest

from fst_ros.cli.figures import main


def _read(path):
    with open(path) as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


@pytest.mark.noble_smoke
def test_figures_cli_writes_csv_and_png(tmp_path):
    assert main(['--out', str(tmp_path), '--no-progress', '--points', '241']) == 0
    for name in ('fig2_constant_moving_load', 'fig4_harmonic_moving_load_40kmh'):
        png = tmp_path / f'{name}.png'
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 10_000
    header, fig2 = _read(tmp_path / 'fig2_constant_moving_load.csv')
    assert header[0] == 's_m' and fig2.shape[1] == 5
    slow, v80, v300 = fig2[:, 1], fig2[:, 2], fig2[:, 4]
    assert np.allclose(slow, slow[::-1], rtol=1e-4)            # quasi-static: symmetric
    assert np.abs(v80 - slow).max() < 0.02 * slow.max()         # "the same up to 80 km/h"
    assert np.abs(v300 - slow).max() > 0.05 * slow.max()        # but not at 300 km/h
    _, fig4 = _read(tmp_path / 'fig4_harmonic_moving_load_40kmh.csv')
    diff = {f: np.abs(fig4[fig4[:, 0] == f, 2] - fig4[fig4[:, 0] == f, 3]).max() /
            np.abs(fig4[fig4[:, 0] == f, 3]).max() for f in (5.0, 10.0, 20.0, 30.0)}
    assert diff[20.0] > 5 * max(diff[5.0], diff[10.0], diff[30.0])


def test_figures_cli_reports_bad_parameter_file(tmp_path, capsys):
    from fst_ros.paramset import config_path
    bad = tmp_path / 'bad.yaml'
    bad.write_text(config_path('track_reference.yaml').read_text().replace('EI1: 10.0e6',
                                                                           'EI1: -10.0e6'))
    assert main(['--out', str(tmp_path), '--track', str(bad), '--no-progress']) == 2
    err = capsys.readouterr().err
    assert 'EI1 must be > 0' in err and str(bad) in err


def test_figures_cli_refuses_an_unwritable_output(tmp_path, capsys):
    blocker = tmp_path / 'file'
    blocker.write_text('x')
    assert main(['--out', str(blocker / 'figs'), '--no-progress']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('fst-track-figures: ') and 'cannot write' in err[0]

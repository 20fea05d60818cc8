"""The README's main job (make demo) replays the underground run and writes its products."""
import json

import pytest

from fst_ros.cli import demo


@pytest.mark.noble_smoke
def test_main_job_writes_bag_summary_and_plot(tmp_path):
    assert demo.main(['--out', str(tmp_path), '--no-progress']) == 0
    out = tmp_path / 'underground_run_predicted'
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['overall']['outputs'] == 3403
    assert set(summary['sections']) == {'fst_underground', 'not floating slab'}
    fst = summary['sections']['fst_underground']
    # 72 km/h over the reference floating slab: a few per mille of dynamic load
    assert 0.985 < fst['dmf_min'] < 0.999 and 1.001 < fst['dmf_max'] < 1.015
    assert 1.5 < fst['rail_displacement_max_mm'] < 2.5
    assert (out / 'prediction.png').is_file() and (out / 'metadata.yaml').is_file()

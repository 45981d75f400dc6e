"""docs/outputs.md against the code: every CSV column and summary field, nothing else."""

import csv
import glob
import json
import os
import re

import pytest

from paduav_control.core.params import load_params
from paduav_sim import scenario

HERE = os.path.dirname(os.path.abspath(__file__))
DOC = os.path.abspath(os.path.join(HERE, '..', '..', '..', 'docs', 'outputs.md'))
PACKAGE = os.path.abspath(os.path.join(HERE, '..', 'paduav_sim'))
ROW = re.compile(r'^\| `([A-Za-z0-9_]+)` \|([^|]*)\|([^|]*)\|(.+)\|\s*$')


def _sections():
    """``{heading: [(name, unit, frame, meaning), ...]}`` of the doc's tables."""
    if not os.path.isfile(DOC):
        pytest.skip(f'{DOC} is not here (package tested outside the repository)')
    out, heading = {}, None
    with open(DOC, encoding='utf-8') as stream:
        for line in stream:
            if line.startswith('## '):
                heading = line[3:].strip()
                continue
            m = ROW.match(line)
            if m and heading:
                out.setdefault(heading, []).append(tuple(x.strip() for x in m.groups()))
    return out


def _rows(section):
    rows = _sections().get(section)
    assert rows, f'{DOC}: no table under "## {section}"'
    for name, unit, frame, meaning in rows:
        assert unit and frame and meaning, f'{DOC}: {name} lacks a unit, frame or meaning'
    return rows


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp('outputs')
    summary, _ = scenario.run(scenario.load_scenario('case1'), 'singularity_free',
                              load_params(), duration=0.2, out_dir=str(out), plots=False)
    with open(out / 'trajectory.csv', newline='', encoding='utf-8') as stream:
        header = next(csv.reader(stream))
    saved = json.loads((out / 'summary.json').read_text())
    return header, saved


def test_every_csv_column_is_documented_in_order(run):
    header, _ = run
    documented = [r[0] for r in _rows('`trajectory.csv`')]
    assert documented == header
    assert header == list(scenario.COLUMNS)


def test_every_summary_field_is_documented(run):
    _, saved = run
    documented = [r[0] for r in _rows('`summary.json`: every run')]
    assert len(documented) == len(set(documented))
    # `plots` is added by write_outputs when it draws the figures (test_plots checks it)
    assert set(documented) == set(saved) | {'plots'}
    assert set(saved['saturated_steps']) == set(scenario.INPUT_COLUMNS)
    plant_doc = {r[0]: r[3] for r in _rows('`summary.json`: every run')}['plant']
    for key in saved['plant']:
        assert f'`{key}`' in plant_doc, f'plant.{key} is not described'


def test_node_stack_fields_exist_in_the_code(run):
    """The stack-only fields are written by the plant node or the bag reader, not headless."""
    _, saved = run
    source = ''
    for path in glob.glob(os.path.join(PACKAGE, '**', '*.py'), recursive=True):
        with open(path, encoding='utf-8') as stream:
            source += stream.read()
    for name, *_ in _rows('`summary.json`: added by the node stack or a bag'):
        assert name not in saved, f'{name} is written by every run: move it to that table'
        assert re.search(rf"(\b{name}=|'{name}')", source), f'{name}: not written anywhere'

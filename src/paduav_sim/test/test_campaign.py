"""The campaign tool: spec validation, distributions, intervals, resume, determinism, a real run.

The small campaigns here fly the real closed loop (full dynamics, controller, delays, noise)
on short hover runs (0.5-1.5 s) so that a handful of runs takes seconds. Intervals are checked
against published values (Newcombe 1998, Table II) and the closed forms at k = 0.
"""

import copy
import io
import json
import math
import os
import textwrap

import numpy as np
import pandas as pd
import pytest

from paduav_control.core import so3
from paduav_control.core.params import load_tree
from paduav_control.core.schema import ConfigError
from paduav_sim import campaign, scenario
from paduav_sim.world import SimWorld

HOVER_SPEC = """
campaign: tiny
runs: 3
seed: 7
scenario: hover
duration: 1.0
metrics: {final_window: 0.5}
criteria:
  diverged: false
  final_position_error: {max: 0.05}
parameters:
  params.noise.position: {scale: {uniform: [1.0, 2.0]}}
  plant.vehicle.mass_body: {scale: {uniform: [0.9, 1.1]}}
  initial.roll_deg: {uniform: [-5.0, 5.0]}
groups:
  - {name: a}
  - name: b
    parameters: {plant.rotor_time_constant: {choice: [0.0, 0.02]}}
"""


def _spec(tmp_path, text, name='spec.yaml'):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return str(path)


def _main(args, capsys):
    code = campaign.main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


# ---------------------------------------------------------------------------- spec parsing
def test_spec_inheritance_and_overrides(tmp_path):
    path, spec, groups = campaign.load_spec(_spec(tmp_path, HOVER_SPEC))
    assert spec['campaign'] == 'tiny' and spec['interval'] == 'wilson'
    a, b = groups
    assert a['scenario'] == b['scenario'] == 'hover' and a['runs'] == 3 and a['seed'] == 7
    assert set(a['parameters']) == {'params.noise.position', 'plant.vehicle.mass_body',
                                    'initial.roll_deg'}
    assert set(b['parameters']) == set(a['parameters']) | {'plant.rotor_time_constant'}
    assert a['metrics'] == {'final_window': 0.5, 'recovery_attitude_bound_deg': 5.0,
                            'recovery_attitude': 'desired'}
    assert a['criteria'] == {'diverged': False, 'final_position_error': {'max': 0.05}}


BAD_SPECS = [
    # (spec text, substrings the one-line message must contain)
    ('critera: {}\ngroups: [{name: a, scenario: hover, runs: 1}]',
     ['critera', "did you mean 'criteria'"]),
    ('groups: [{name: a, scenario: hover, runs: 1, sed: 3}]', ['groups[0]', 'sed',
                                                             "did you mean 'seed'"]),
    ('groups: [{name: a, scenario: hover, runs: 1, criteria: {final_pos_error: {max: 1}}}]',
     ['criteria.final_pos_error', "did you mean 'final_position_error'"]),
    ('groups: [{name: a, scenario: hover, runs: 1, criteria: {max_thrust: {maximum: 1}}}]',
     ['max_thrust.maximum', "did you mean 'max'"]),
    ('groups: [{name: a, scenario: hover, runs: 1, criteria: {diverged: 0}}]',
     ['criteria.diverged', 'true or false']),
    ('groups: [{name: a, scenario: hover, runs: 1,\n'
     '  parameters: {params.delays.position: {unifrom: [0, 1]}}}]',
     ['params.delays.position.unifrom', "did you mean 'uniform'"]),
    ('groups: [{name: a, scenario: hover, runs: 1,\n'
     '  parameters: {params.delays.postion: {uniform: [0, 0.1]}}}]',
     ['params.delays.postion', "did you mean 'params.delays.position'"]),
    ('groups: [{name: a, scenario: hover, runs: 1,\n'
     '  parameters: {params.noise.attitude: 0.1}}]',
     ['params.noise.attitude', "did you mean 'params.noise.attitude_deg'"]),
    ('groups: [{name: a, scenario: hover, runs: 1,\n'
     '  parameters: {plant.vehicle.mass_bdy: 1.0}}]',
     ['plant.vehicle.mass_bdy', "did you mean 'plant.vehicle.mass_body'"]),
    ('groups: [{name: a, scenario: hover, runs: 1,\n'
     '  parameters: {initial.rol_deg: 1.0}}]', ['initial.rol_deg', 'initial.roll_deg']),
    ('groups: [{name: a, scenario: hover, runs: 1,\n'
     '  parameters: {params.delays.position: {uniform: [0.1, 0.0]}}}]', ['high below low']),
    ('groups: [{name: a, scenario: hover, runs: 1,\n'
     '  parameters: {params.delays.position: {normal: [0.1, -1]}}}]', ['negative std']),
    ('groups: [{name: a, scenario: hover, runs: 1,\n'
     '  parameters: {params.delays.position: {uniform: [0.0, 0.1], normal: [0, 1]}}}]',
     ['exactly one of']),
    ('groups: [{name: a, scenario: hover, runs: 1,\n'
     '  parameters: {params.delays.position: {uniform: [-0.2, -0.1]}}}]',
     ['run 0', 'refused', 'hover.yaml: params.delays.position: must be >= 0']),
    ('groups: [{name: a, scenario: hover, runs: 1,\n'
     '  parameters: {plant.vehicle.mass_body: {uniform: [-2.0, -1.0]}}}]',
     ['run 0', 'refused', 'hover.yaml: plant.vehicle.mass_body: must be > 0']),
    ('groups: [{name: a, scenario: hover, runs: 1,\n'
     '  parameters: {plant.hinge.friction: 0.1}}]',
     ['plant.hinge.friction', "did you mean 'plant.hinge.friction_"]),
    ('groups: [{name: a, scenario: hover, runs: 1,\n'
     '  parameters: {plant.vehicle.inertia_body: {uniform: [[1, 1], [2, 2]]}}}]',
     ['plant.vehicle.inertia_body', 'shape']),
    ('groups: [{name: a, scenario: hover, runs: 0}]', ['groups[0] (a).runs', '>= 1']),
    ('groups: [{name: a, scenario: hover, runs: 2.5}]', ['runs', 'integer']),
    ('groups: [{name: a, scenario: hover}]', ['runs: missing']),
    ('groups: [{name: a, scenario: hover, runs: 1, seed: -1}]', ['seed', '>= 0']),
    ('groups: [{name: a, scenario: hover, runs: 1, controller: pid}]',
     ['controller', "'pid' is not one of"]),
    ('groups: [{name: a, scenario: nosuchscenario, runs: 1}]', ['scenario', 'not found']),
    ('groups: [{name: a, scenario: hover, runs: 1}, {name: a, scenario: hover, runs: 1}]',
     ['used twice']),
    ('groups: [{name: a, scenario: hover, runs: 1, duration: 1.0,\n'
     '  metrics: {final_window: 2.0}}]', ['final_window', 'longer than the duration']),
    ('interval: agresti\ngroups: [{name: a, scenario: hover, runs: 1}]',
     ['interval', 'wilson, clopper_pearson']),
    ('groups: []', ['groups', 'non-empty list']),
    ('groups: [{name: a, scenario: hover, runs: 1]', ['malformed YAML']),
]


@pytest.mark.parametrize('text, expected', BAD_SPECS)
def test_bad_spec_is_one_line_exit_2(tmp_path, capsys, text, expected):
    path = _spec(tmp_path, text)
    code, out, err = _main([path, '--out', str(tmp_path / 'out'), '--no-progress'], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith('campaign: error: ') and 'Traceback' not in err
    assert path in lines[0]
    for text in expected:
        assert text in lines[0], lines[0]
    assert not os.path.exists(tmp_path / 'out' / 'runs.csv')


def test_plant_keys_are_the_scenario_schemas():
    """A plant.* path is a key of the scenario's plant: block, checked by its schema."""
    mapping = campaign.apply_values(scenario.load_scenario('hover'),
                                    {'plant.hinge_friction': 0.1})
    with pytest.raises(ConfigError, match=r'hover.yaml: plant.hinge_friction: unknown key'):
        scenario.resolve(mapping, source=scenario.find_scenario('hover'))


def test_bad_command_line(tmp_path, capsys):
    path = _spec(tmp_path, HOVER_SPEC)
    code, _, err = _main([path, '--workers', '0'], capsys)
    assert code == 2 and '--workers' in err and len(err.strip().splitlines()) == 1
    code, _, err = _main([path, '--groups', 'a,bb'], capsys)
    assert code == 2 and "did you mean 'b'" in err


# ---------------------------------------------------------------------------- adapter
def test_params_set_model_and_plant_plant_sets_plant_only():
    doc = scenario.load_scenario('hover')
    before = copy.deepcopy(dict(doc))
    mapping = campaign.apply_values(doc, {
        'params.delays.position': 0.04, 'params.noise.attitude_deg': 0.5,
        'plant.vehicle.mass_body': 2.0, 'plant.rotor_time_constant': 0.03,
        'initial.roll_deg': 30.0, 'duration': 0.05})
    assert dict(doc) == before                                        # a copy
    run = {'scenario': mapping, 'source': doc.path, 'params': load_tree(), 'seed': 0}
    scn = campaign.resolve_run(run)
    model, plant = scn.params, scn.plant
    assert model.vehicle.mass_body == 1.251 and plant.vehicle.mass_body == 2.0
    assert model.raw['sim']['rotor_time_constant'] == 0.0 and plant.rotor_time_constant == 0.03
    # params.* reach the world the controller flies in: its delays and noise
    world = SimWorld(model, plant=plant)
    assert world.delays['position'] == 0.04 and world.make_delays().lines['position'].delay \
        == 0.04
    assert world.noise['attitude'] == pytest.approx(math.radians(0.5))
    assert world.sim_cfg['rotor_time_constant'] == 0.03
    roll = so3.matrix_to_euler_zyx(so3.quat_to_matrix(scn.initial.q))[0]
    assert roll == pytest.approx(math.radians(30.0))
    assert scn.duration == 0.05
    # the flown run: the plant carries the drawn mass, the controller's model does not
    summary, _ = scenario.run(scn, 'singularity_free', seed=0)
    m_sub = model.vehicle.mass_subplane
    assert summary['plant_mass_total'] == pytest.approx(2.0 + 2 * m_sub)
    assert summary['model_mass_total'] == pytest.approx(1.251 + 2 * m_sub)


def test_scale_of_a_plant_path_is_relative_to_this_runs_model(tmp_path):
    spec = _spec(tmp_path, """
        groups:
          - name: a
            scenario: hover
            runs: 4
            parameters:
              params.vehicle.mass_body: {uniform: [1.0, 2.0]}
              plant.vehicle.mass_body: {scale: 1.5}
              plant.vehicle.inertia_body: {scale: {uniform: [0.8, 1.2]}}
        """)
    path, _, groups = campaign.load_spec(spec)
    runs = campaign.expand_runs(path, groups)
    for run in runs:
        v = run['values']
        assert v['plant.vehicle.mass_body'] == pytest.approx(1.5 * v['params.vehicle.mass_body'])
        f = np.array(v['plant.vehicle.inertia_body']) / np.array([0.019, 0.021, 0.039])
        assert np.all((f >= 0.8) & (f <= 1.2)) and len(set(f.round(12))) == 3  # per axis


def test_config_layer_reaches_the_model_and_the_run_key(tmp_path, capsys):
    """A partial --config is merged over config/paduav.yaml, resolved, and part of the key."""
    spec = _spec(tmp_path, HOVER_SPEC)
    cfg = tmp_path / 'cfg.yaml'
    cfg.write_text('/**:\n  ros__parameters:\n    gains: {k_p: 1.5}\n')
    path, _, groups = campaign.load_spec(spec)
    plain, tuned = campaign.expand_runs(path, groups), campaign.expand_runs(path, groups,
                                                                            str(cfg))
    for a, b in zip(plain, tuned):
        assert a['values'] == b['values'] and a['key'] != b['key']
    assert campaign.resolve_run(tuned[0]).params.gains.k_p == 1.5
    assert campaign.resolve_run(plain[0]).params.gains.k_p != 1.5
    cfg.write_text('/**:\n  ros__parameters:\n    gains: {k_pp: 1.5}\n')
    code, _, err = _main([spec, '--config', str(cfg), '--no-progress'], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and 'Traceback' not in err
    assert str(cfg) in err and 'gains.k_pp' in err


# ---------------------------------------------------------------------------- distributions
def _draws(spec, default, n=20000):
    dist = campaign.parse_distribution('x.yaml', 'p', spec)
    return np.array([campaign.draw(dist, default, np.random.default_rng(k)) for k in range(n)])


def test_draws_are_seeded():
    dist = campaign.parse_distribution('x.yaml', 'p', {'normal': [1.0, 2.0]})
    a = [campaign.draw(dist, 0.0, np.random.default_rng(np.random.SeedSequence([1, i])))
         for i in range(5)]
    b = [campaign.draw(dist, 0.0, np.random.default_rng(np.random.SeedSequence([1, i])))
         for i in range(5)]
    assert a == b and len(set(a)) == 5


def test_uniform_moments():
    x = _draws({'uniform': [2.0, 5.0]}, 0.0)
    n = x.size
    assert x.min() >= 2.0 and x.max() <= 5.0
    var = 9.0 / 12.0
    assert abs(x.mean() - 3.5) < 4 * math.sqrt(var / n)
    assert abs(x.var() - var) < 4 * var * math.sqrt(0.8 / n)     # Var(s^2) = 0.8 sigma^4 / n


def test_normal_moments():
    x = _draws({'normal': [-1.0, 0.5]}, 0.0)
    n = x.size
    assert abs(x.mean() + 1.0) < 4 * 0.5 / math.sqrt(n)
    assert abs(x.std() - 0.5) < 4 * 0.5 / math.sqrt(2 * n)
    skew = np.mean(((x + 1.0) / 0.5) ** 3)
    assert abs(skew) < 4 * math.sqrt(6.0 / n)


def test_choice_frequencies():
    x = _draws({'choice': [0.0, 1.0, 7.0]}, 0.0, n=9000)
    for v in (0.0, 1.0, 7.0):
        p = np.mean(x == v)
        assert abs(p - 1 / 3) < 4 * math.sqrt(2 / 9 / x.size)
    assert set(np.unique(x)) == {0.0, 1.0, 7.0}


def test_scale_is_relative_to_the_default_per_component():
    x = _draws({'scale': {'uniform': [0.9, 1.1]}}, [2.0, 10.0, 0.5], n=5000)
    assert x.shape == (5000, 3)
    f = x / np.array([2.0, 10.0, 0.5])
    assert np.all((f >= 0.9) & (f <= 1.1))
    assert np.allclose(f.mean(axis=0), 1.0, atol=4 * 0.2 / math.sqrt(12 * 5000))
    assert abs(np.corrcoef(f[:, 0], f[:, 1])[0, 1]) < 4 / math.sqrt(5000)  # independent
    assert np.all(_draws({'scale': 3.0}, 0.25, n=3) == 0.75)


def test_clip_and_vector_bounds():
    x = _draws({'normal': [0.0, 1.0], 'clip': [-0.5, 0.5]}, 0.0, n=4000)
    assert x.min() == -0.5 and x.max() == 0.5
    y = _draws({'uniform': [[0, 10, 20], [1, 11, 21]]}, [0.0, 0.0, 0.0], n=2000)
    assert np.all(y.min(axis=0) >= [0, 10, 20]) and np.all(y.max(axis=0) <= [1, 11, 21])
    assert np.all(_draws([1.0, 2.0], [0.0, 0.0], n=2) == [1.0, 2.0])


def test_each_parameter_has_its_own_stream(tmp_path):
    """Adding a parameter leaves the other parameters' draws and the seeds unchanged."""
    one = _spec(tmp_path, HOVER_SPEC, 'one.yaml')
    two = _spec(tmp_path, HOVER_SPEC.replace(
        '  initial.roll_deg: {uniform: [-5.0, 5.0]}\n',
        '  initial.roll_deg: {uniform: [-5.0, 5.0]}\n  initial.pitch_deg: {uniform: [0, 1]}\n'),
        'two.yaml')
    r1 = campaign.expand_runs(*campaign.load_spec(one)[::2])
    r2 = campaign.expand_runs(*campaign.load_spec(two)[::2])
    for a, b in zip(r1, r2):
        assert a['seed'] == b['seed']
        assert all(b['values'][k] == v for k, v in a['values'].items())
        assert a['key'] != b['key']
    assert [r['seed'] for r in r1] == [7, 8, 9, 7, 8, 9]


# ---------------------------------------------------------------------------- intervals
# Newcombe (1998), Stat. Med. 17:857, Table II: methods 3 (Wilson score) and 5 (exact).
NEWCOMBE = [
    (81, 263, (0.2553, 0.3662), (0.2527, 0.3676)),
    (15, 148, (0.0624, 0.1605), (0.0578, 0.1617)),
    (0, 20, (0.0000, 0.1611), (0.0000, 0.1684)),
    (1, 29, (0.0061, 0.1718), (0.0009, 0.1776)),
]


@pytest.mark.parametrize('k, n, wilson, exact', NEWCOMBE)
def test_intervals_against_published_values(k, n, wilson, exact):
    assert campaign.proportion_ci(k, n, 0.95, 'wilson') == pytest.approx(wilson, abs=6e-5)
    assert campaign.proportion_ci(k, n, 0.95, 'clopper_pearson') == pytest.approx(exact,
                                                                                  abs=6e-5)


@pytest.mark.parametrize('n', [1, 5, 30, 100, 1000])
def test_intervals_closed_forms_at_zero_and_all(n):
    z = 1.959963984540054
    lo, hi = campaign.proportion_ci(0, n, 0.95, 'wilson')
    assert lo == pytest.approx(0.0, abs=1e-12) and hi == pytest.approx(z * z / (n + z * z))
    lo, hi = campaign.proportion_ci(0, n, 0.95, 'clopper_pearson')
    assert lo == 0.0 and hi == pytest.approx(1.0 - 0.025 ** (1.0 / n))
    lo, hi = campaign.proportion_ci(n, n, 0.95, 'clopper_pearson')
    assert hi == 1.0 and lo == pytest.approx(0.025 ** (1.0 / n))


# ---------------------------------------------------------------------------- metrics
def test_recovery_time():
    t = np.arange(10) * 0.5
    assert campaign.recovery_time(t, np.zeros(10), 0.1) == 0.0
    err = np.array([1, 1, 0, 1, 0, 0, 0, 0, 0, 0], dtype=float)
    assert campaign.recovery_time(t, err, 0.1) == 2.0     # last excursion at t = 1.5
    err[-1] = 1.0
    assert campaign.recovery_time(t, err, 0.1) == math.inf
    err = np.zeros(10)
    err[4] = np.nan
    assert campaign.recovery_time(t, err, 0.1) == 2.5     # NaN is not "below"


def test_reference_attitude_error_is_the_geodesic_angle():
    rng = np.random.default_rng(3)
    n = 200
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    theta = rng.uniform(-math.pi, math.pi, n)
    psi = rng.uniform(-math.pi, math.pi, n)
    table = {'qx': q[:, 0], 'qy': q[:, 1], 'qz': q[:, 2], 'qw': q[:, 3],
             'theta_ref': theta, 'psi_ref': psi}
    got = campaign.reference_attitude_error(table)
    for i in range(n):
        R = so3.quat_to_matrix(q[i])
        R_ref = so3.euler_zyx_to_matrix(0.0, theta[i], psi[i])
        want = np.linalg.norm(so3.log_so3(R_ref.T @ R))
        assert got[i] == pytest.approx(want, abs=1e-7)


def test_evaluate():
    crit = {'diverged': False, 'final_position_error': {'max': 0.1},
            'recovery_time': {'max': 3.0, 'min': 0.0}}
    ok = campaign.evaluate({'diverged': False, 'final_position_error': 0.1,
                            'recovery_time': math.inf}, crit)
    assert ok == {'diverged': True, 'final_position_error': True, 'recovery_time': False}
    ok = campaign.evaluate({'diverged': True, 'final_position_error': math.nan,
                            'recovery_time': 1.0}, crit)
    assert ok == {'diverged': False, 'final_position_error': False, 'recovery_time': True}


# ---------------------------------------------------------------------------- real runs
def _read(out):
    return (out / 'runs.csv').read_bytes()


def test_resume_skips_finished_runs_and_rescoring_needs_no_run(tmp_path, capsys):
    spec = _spec(tmp_path, HOVER_SPEC)
    out = tmp_path / 'out'
    code, text, _ = _main([spec, '--out', str(out), '--no-progress', '--no-plots'], capsys)
    assert code == 0 and '6 runs executed, 0 already done' in text
    first = _read(out)
    journal = out / 'journal.jsonl'
    assert len(journal.read_text().splitlines()) == 6
    code, text, _ = _main([spec, '--out', str(out), '--no-progress', '--no-plots'], capsys)
    assert code == 0 and '0 runs executed, 6 already done' in text
    assert _read(out) == first
    # an interrupted campaign: two entries lost, the last one torn mid-line
    lines = journal.read_text().splitlines(keepends=True)
    journal.write_text(''.join(lines[:4]) + lines[4][:40])
    code, text, _ = _main([spec, '--out', str(out), '--no-progress', '--no-plots'], capsys)
    assert code == 0 and '2 runs executed, 4 already done' in text
    assert _read(out) == first
    # new criteria re-score the same runs without running them
    spec2 = _spec(tmp_path, HOVER_SPEC.replace('{max: 0.05}', '{max: 0.000001}'), 'spec2.yaml')
    code, text, _ = _main([spec2, '--out', str(out), '--no-progress', '--no-plots'], capsys)
    assert code == 0 and '0 runs executed, 6 already done' in text
    df = pd.read_csv(out / 'runs.csv')
    assert not df['pass'].any() and not df['ok.final_position_error'].any()
    # a changed distribution is a different run
    spec3 = _spec(tmp_path, HOVER_SPEC.replace('[-5.0, 5.0]', '[-6.0, 6.0]'), 'spec3.yaml')
    code, text, _ = _main([spec3, '--out', str(out), '--no-progress', '--no-plots',
                           '--runs', '1'], capsys)
    assert code == 0 and '2 runs executed, 0 already done' in text


def test_same_table_with_one_two_workers_and_dask(tmp_path, capsys):
    from distributed import LocalCluster
    spec = _spec(tmp_path, HOVER_SPEC.replace('runs: 3', 'runs: 2'))
    tables = []
    for k, extra in enumerate((['--workers', '1'], ['--workers', '2'])):
        out = tmp_path / f'w{k}'
        code, _, err = _main([spec, '--out', str(out), '--no-progress', '--no-plots', *extra],
                             capsys)
        assert code == 0, err
        tables.append(_read(out))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        out = tmp_path / 'dask'
        code, _, err = _main([spec, '--out', str(out), '--no-progress', '--no-plots',
                              '--scheduler', cluster.scheduler_address], capsys)
        assert code == 0, err
        tables.append(_read(out))
    assert tables[0] == tables[1] == tables[2]
    df = pd.read_csv(io.BytesIO(tables[0]))
    assert len(df) == 4 and list(df['group']) == ['a', 'a', 'b', 'b']
    a, b = df[df['group'] == 'a'], df[df['group'] == 'b']
    assert a['final_position_error'].nunique() == 2       # different seeds, different runs
    # paired design: group b's run i has a's seed and draws, plus its rotor lag
    for i in range(2):
        ra, rb = a.iloc[i], b.iloc[i]
        assert ra['seed'] == rb['seed'] and ra['initial.roll_deg'] == rb['initial.roll_deg']
        same = ra['final_position_error'] == rb['final_position_error']
        assert same == (rb['plant.rotor_time_constant'] == 0.0)


def test_small_real_campaign_end_to_end(tmp_path, capsys):
    """Drawn values reach the plant and not the controller; outputs; the summary's interval."""
    spec = _spec(tmp_path, """
        campaign: e2e
        scenario: hover
        duration: 1.5
        runs: 3
        seed: 11
        interval: clopper_pearson
        target: 0.5
        metrics: {final_window: 0.5}
        criteria:
          diverged: false
          final_position_error: {max: 0.15}
          recovery_time: {max: 1.0}
        groups:
          - name: nominal               # 4-8 cm after 1.5 s (the disturbance's transient)
          - name: heavy                 # 40 % more mass the controller does not know: it sinks
            parameters: {plant.vehicle.mass_body: {scale: 2.2}}
          - name: rolled                # a 25 deg initial roll, recovered
            parameters: {initial.roll_deg: {uniform: [20.0, 25.0]}}
        """)
    out = tmp_path / 'out'
    code, text, _ = _main([spec, '--out', str(out), '--no-progress', '--format', 'parquet'],
                          capsys)
    assert code == 0
    df = pd.read_parquet(out / 'runs.parquet')
    assert not (out / 'runs.csv').exists()
    assert len(df) == 9 and not df['diverged'].any()
    nominal, heavy, rolled = (df[df['group'] == g] for g in ('nominal', 'heavy', 'rolled'))
    # the same seeds: the nominal runs stay within 15 cm, the heavy ones sink (1.9 m measured)
    assert (heavy['final_position_error'].to_numpy() >
            nominal['final_position_error'].to_numpy() + 0.5).all()
    assert nominal['pass'].all() and not heavy['ok.final_position_error'].any()
    # the drawn roll is the initial attitude error (the desired attitude is level at t = 0)
    assert (rolled['max_attitude_error_deg'] >= rolled['initial.roll_deg'] - 1.0).all()
    assert (rolled['recovery_time'] > 0.0).all() and (nominal['recovery_time'] == 0.0).all()
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['interval'] == 'clopper_pearson'
    for g in summary['groups']:
        sub = df[df['group'] == g['name']]
        k, n = int(sub['pass'].sum()), len(sub)
        assert (g['passed'], g['runs']) == (k, n)
        assert g['interval'] == pytest.approx(
            list(campaign.proportion_ci(k, n, 0.95, 'clopper_pearson')))
        assert g['target_met'] == (k / n >= 0.5)
    plots = set(summary['plots'])
    assert 'plots/success_vs_initial.roll_deg.png' in plots
    assert {'plots/hist_final_position_error.png', 'plots/hist_recovery_time.png'} <= plots
    for p in plots:
        assert (out / p).stat().st_size > 1000
    md = (out / 'summary.md').read_text()
    assert 'Clopper-Pearson' in md and '| heavy | hover | singularity_free | 0 / 3 |' in md

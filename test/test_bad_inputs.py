"""Bad inputs on both runners: exit code 2, one line naming the culprit, no traceback.

Each case is a scenario file, a parameter file or a command line of our own, given to the
headless runner (``scenario``) and to the node stack (``stack``); the stack checks everything
before it starts a process, so none of these cases starts a node. Most cases call the two
``main`` functions in this process (stderr captured); a sample of them runs the real
executables as processes, to check the exit status and that no traceback is printed.
"""

import os
import re
import subprocess
import sys

import pytest

from paduav_sim import scenario as headless

stack = pytest.importorskip('paduav_control.nodes.stack')

CASE1 = """name: case1
duration: 25.0
initial: {p: [0.0, 0.0, 1.0]}
reference:
  position: {type: hold, p: [0.0, 0.0, 1.0]}
  pitch:
    type: segments
    start_deg: 0.0
    segments:
      - {type: hold, duration: 2.0}
      - {type: step, duration: 8.0, to_deg: 90.0}
  yaw: {type: constant, value_deg: 0.0}
"""


def _scn(text):
    return ('scenario', text)


def _cfg(body):
    return ('config', '/**:\n  ros__parameters:\n' + ''.join(
        f'    {line}\n' for line in body.splitlines()))


# (id, file or None, extra argv, expected text in the one-line message, runners)
BOTH = ('headless', 'stack')
CASES = [
    # ---- scenario files
    ('typo_duration', _scn(CASE1.replace('duration: 25.0', 'duraton: 25.0')), [],
     'duraton: unknown key (did you mean duration?)', BOTH),
    ('typo_reference', _scn(CASE1.replace('reference:', 'refrence:')), [],
     'refrence: unknown key (did you mean reference?)', BOTH),
    ('typo_pitch_deg', _scn(CASE1.replace('initial: {p: [0.0, 0.0, 1.0]}',
                                          'initial: {p: [0.0, 0.0, 1.0], pich_deg: 3}')), [],
     'initial.pich_deg: unknown key (did you mean initial.pitch_deg?)', BOTH),
    ('typo_t0', _scn(CASE1.replace('{type: hold, p: [0.0, 0.0, 1.0]}',
                                   '{type: circle, center: [0, 0, 1], radius: 1, period: 20, '
                                   't_0: 0}')), [],
     'reference.position.t_0: unknown key (did you mean reference.position.t0?)', BOTH),
    ('bare_angle', _scn(CASE1.replace('{type: constant, value_deg: 0.0}',
                                      '{type: constant, value: 90}')), [],
     'angles are given in degrees: write reference.yaw.value_deg', BOTH),
    ('bare_angle_segment', _scn(CASE1.replace('to_deg: 90.0', 'to: 90')), [],
     'reference.pitch.segments[1].to: angles are given in degrees', BOTH),
    ('unknown_axis_key', _scn(CASE1.replace('{type: hold, p: [0.0, 0.0, 1.0]}',
                                            '{type: hold, p: [0, 0, 1], axis: z}')), [],
     'reference.position.axis: unknown key', BOTH),
    ('negative_duration', _scn(CASE1.replace('duration: 25.0', 'duration: -5')), [],
     'duration: must be > 0 s, got -5', BOTH),
    ('nan_duration', _scn(CASE1.replace('duration: 25.0', 'duration: .nan')), [],
     'duration: must be finite', BOTH),
    ('string_duration', _scn(CASE1.replace('duration: 25.0', 'duration: ten')), [],
     "duration: expected a number, got 'ten'", BOTH),
    ('missing_step_duration', _scn(CASE1.replace('{type: step, duration: 8.0, to_deg: 90.0}',
                                                 '{type: step, to_deg: 90.0}')), [],
     'missing key reference.pitch.segments[1].duration', BOTH),
    ('missing_reference', _scn(CASE1.split('reference:')[0]), [],
     'missing key reference', BOTH),
    ('list_of_ramps', _scn(CASE1.split('  pitch:')[0] + '  pitch:\n    - {type: step}\n'
                           '  yaw: {type: constant, value_deg: 0.0}\n'), [],
     'reference.pitch: expected a mapping with a type', BOTH),
    ('unknown_segment_type', _scn(CASE1.replace('type: step', 'type: steep')), [],
     "unknown type 'steep'; one of hold, ramp, step (did you mean 'step'?)", BOTH),
    ('params_unknown_gain', _scn(CASE1 + 'params: {gains: {k_ksi: 1.0}}\n'), [],
     'params.gains.k_ksi: unknown key (did you mean params.gains.k_xi?)', BOTH),
    ('plant_zero_mass', _scn(CASE1 + 'plant: {vehicle: {mass_body: 0}}\n'), [],
     'plant.vehicle.mass_body: must be > 0 kg, got 0', BOTH),
    ('thrust_loss_factor', _scn(CASE1 + 'events:\n  - {type: thrust_loss, t0: 5, subplane: 1, '
                                'factor: 1.5}\n'), [],
     'events[0].factor: must be <= 1, got 1.5', BOTH),
    ('thrust_loss_subplane', _scn(CASE1 + 'events:\n  - {type: thrust_loss, t0: 5, '
                                  'subplane: 3, factor: 0.5}\n'), [],
     'events[0].subplane: must be <= 2, got 3', BOTH),
    ('dropout_stream', _scn(CASE1 + 'events:\n  - {type: sensor_dropout, t0: 5, duration: 1, '
                            'streams: [gps]}\n'), [],
     "events[0].streams: 'gps' is not one of position", BOTH),
    ('gust_shape', _scn(CASE1 + 'events:\n  - {type: gust, shape: cosine, t0: 5, duration: 1, '
                        'force: [1, 0, 0]}\n'), [],
     "events[0].shape: 'cosine' is not one of step, one_cosine (did you mean 'one_cosine'?)",
     BOTH),
    ('one_waypoint', _scn(CASE1.split('reference:')[0] + 'reference:\n  waypoints:\n'
                          '    method: minimum_snap\n    max_velocity: 1\n'
                          '    max_acceleration: 1\n    max_angular_rate_deg: 30\n'
                          '    max_angular_acceleration_deg: 30\n'
                          '    points: [{p: [0, 0, 1], pitch_deg: 0, yaw_deg: 0}]\n'), [],
     'reference.waypoints.points: expected at least 2 items, got 1', BOTH),
    ('waypoints_and_position', _scn(CASE1.replace('reference:\n', 'reference:\n  waypoints: '
                                                  '{}\n')), [],
     'reference: give one of waypoints, csv or position/pitch/yaw', BOTH),
    ('pitch_past_hinge_stop', _scn(CASE1.replace('to_deg: 90.0', 'to_deg: 180.0')), [],
     'would leave the hinge range hinge.range_deg [-150.0, 150.0]', BOTH),
    ('csv_missing', _scn(CASE1.split('reference:')[0] + 'reference:\n  csv: '
                         '{file: no_such.csv}\n'), [],
     'reference.csv.file:', BOTH),
    ('initial_p_size', _scn(CASE1.replace('initial: {p: [0.0, 0.0, 1.0]}',
                                          'initial: {p: [0.0, 1.0]}')), [],
     'initial.p: expected 3 values, got 2', BOTH),
    ('malformed_scenario', _scn('name: x\nreference: [\n'), [], 'malformed YAML', BOTH),
    ('scenario_not_a_mapping', _scn('- 1\n- 2\n'), [], 'expected a mapping', BOTH),
    ('scenario_not_found', None, ['--scenario', 'case3'],
     "scenario 'case3' not found", BOTH),
    # ---- parameter files (--config, partial, merged over config/paduav.yaml)
    ('config_unknown_key', _cfg('gains: {k_ksi: 1.0}'), [],
     'gains.k_ksi: unknown key (did you mean gains.k_xi?)', BOTH),
    ('config_negative_gain', _cfg('gains: {k_p: -1}'), [],
     'gains.k_p: must be > 0 1/s^2, got -1', BOTH),
    ('config_bare_angle', _cfg('noise: {attitude: 0.2}'), [],
     'write noise.attitude_deg', BOTH),
    ('config_not_an_angle', _cfg('noise: {position_deg: 0.2}'), [],
     'noise.position_deg: position is not an angle', BOTH),
    ('config_string_delay', _cfg('delays: {position: fast}'), [],
     "delays.position: expected a number, got 'fast'", BOTH),
    ('config_bad_choice', _cfg('nodes: {controller: singular_free}'), [],
     "'singular_free' is not one of singularity_free, baseline (did you mean "
     "'singularity_free'?)", BOTH),
    ('config_vector_length', _cfg('vehicle: {torque_max: [1.0, 2.0]}'), [],
     'vehicle.torque_max: expected 3 values, got 2', BOTH),
    ('config_unknown_section', _cfg('gain: {k_p: 1.0}'), [],
     'gain: unknown key (did you mean gains?)', BOTH),
    ('config_not_ros_file', ('config', 'gains: {k_p: 1.0}\n'), [],
     'expected a node entry with only ros__parameters', BOTH),
    ('config_negative_delay', _cfg('delays: {joint_rate: -0.01}'), [],
     'delays.joint_rate: must be >= 0 s, got -0.01', BOTH),
    ('config_missing_file', None, ['--config', '/no/such/paduav.yaml'],
     '/no/such/paduav.yaml: cannot read', BOTH),
    # ---- command lines
    ('duration_nan', None, ['--duration', 'nan'], 'must be a finite number of seconds > 0',
     BOTH),
    ('duration_negative', None, ['--duration', '-5'], 'argument --duration', BOTH),
    ('seed_negative', None, ['--seed', '-1'], 'argument --seed: must be in [0, 2147483647]',
     BOTH),
    ('seed_text', None, ['--seed', 'one'], 'argument --seed: expected an integer >= 0', BOTH),
    ('controller_choice', None, ['--controller', 'pid'], "argument --controller: invalid "
     "choice: 'pid'", BOTH),
    ('unknown_option', None, ['--bogus'], 'unrecognized arguments: --bogus', BOTH),
    ('out_is_a_file', 'out_file', [], 'exists and is not a directory', BOTH),
    ('ros_p_unknown', None, ['--ros-args', '-p', 'gains.k_ksi:=1.0'],
     '--ros-args -p gains.k_ksi: unknown key (did you mean gains.k_xi?)', BOTH),
    ('ros_p_range', None, ['--ros-args', '-p', 'gains.k_p:=-1'],
     '--ros-args -p gains.k_p: must be > 0', BOTH),
    ('ros_p_syntax', None, ['--ros-args', '-p', 'gains.k_p'], 'expected NAME:=VALUE', BOTH),
    ('ros_p_section', None, ['--ros-args', '-p', 'gains:=1'], 'is a section, not a value',
     BOTH),
    ('ros_p_bare_angle', None, ['--ros-args', '-p', 'noise.attitude:=0.1'],
     'write noise.attitude_deg', BOTH),
    ('ros_params_file_bad', _cfg('sim: {physics_backend: fortran}'), ['--ros-args',
                                                                      '--params-file', '{cfg}'],
     "sim.physics_backend: 'fortran' is not one of auto, compiled, python", BOTH),
    ('headless_remap', None, ['--ros-args', '-r', 'a:=b'],
     'the headless runner takes only -p NAME:=VALUE', ('headless',)),
    ('stack_missing_bag', None, ['--from-bag', '/no/such.bag'], 'no such bag', ('stack',)),
    ('stack_domain_id', None, ['--domain-id', '999'], 'argument --domain-id: must be in',
     ('stack',)),
    ('stack_record_exists', 'record_exists', [], 'exists; remove it or choose another path',
     ('stack',)),
    ('stack_mode_choice', None, ['--mode', 'fast'], 'argument --mode: invalid choice',
     ('stack',)),
]


def _argv(tmp_path, file, extra):
    """The command line of a case (its file written in ``tmp_path``)."""
    argv = ['--out', str(tmp_path / 'out')]
    kind = file[0] if isinstance(file, tuple) else file
    if kind == 'scenario':
        path = tmp_path / 'bad_scenario.yaml'
        path.write_text(file[1])
        argv += ['--scenario', str(path)]
    elif kind == 'config':
        path = tmp_path / 'bad_config.yaml'
        path.write_text(file[1])
        if '{cfg}' not in extra:
            argv += ['--config', str(path)]
        extra = [str(path) if a == '{cfg}' else a for a in extra]
    elif kind == 'out_file':
        (tmp_path / 'a_file').write_text('keep me')
        argv = ['--out', str(tmp_path / 'a_file')]
    elif kind == 'record_exists':
        (tmp_path / 'bag').mkdir()
        argv += ['--record', str(tmp_path / 'bag')]
    if '--scenario' not in argv and '--scenario' not in extra and '--from-bag' not in extra:
        argv += ['--scenario', 'case1']
    if '--ros-args' in extra:   # the runner's own options first, then the ROS habit
        i = extra.index('--ros-args')
        return argv + extra[:i] + extra[i:]
    return argv + extra


RUNNERS = {'headless': headless.main, 'stack': stack.main}


def _params():
    for case_id, file, extra, text, runners in CASES:
        for runner in runners:
            yield pytest.param(runner, file, extra, text, id=f'{runner}-{case_id}')


def test_at_least_thirty_bad_inputs_on_each_runner():
    assert sum('headless' in c[4] for c in CASES) >= 30
    assert sum('stack' in c[4] for c in CASES) >= 30


@pytest.mark.parametrize('runner, file, extra, text', list(_params()))
def test_bad_input_is_one_line_exit_2(runner, file, extra, text, tmp_path, capsys):
    argv = _argv(tmp_path, file, extra)
    try:
        code = RUNNERS[runner](argv)
    except SystemExit as exc:       # argparse errors (cli.Parser: one line, exit 2)
        code = exc.code
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert code == 2, (argv, captured.err, captured.out)
    assert len(lines) == 1, captured.err
    prog = 'scenario' if runner == 'headless' else 'stack'
    assert lines[0].startswith(f'{prog}: error: '), lines[0]
    assert text in lines[0], lines[0]
    assert 'Traceback' not in captured.err + captured.out
    # nothing was run or written
    out = tmp_path / 'out'
    assert not (out / 'summary.json').exists() and not (out / 'params.yaml').exists()
    if file == 'out_file':
        assert (tmp_path / 'a_file').read_text() == 'keep me'


PROCESS_CASES = ('typo_duration', 'bare_angle', 'config_unknown_key', 'duration_nan',
                 'seed_negative', 'ros_p_unknown', 'out_is_a_file', 'malformed_scenario')


@pytest.mark.parametrize('runner', ['headless', 'stack'])
@pytest.mark.parametrize('case_id', PROCESS_CASES)
def test_bad_input_as_a_process(runner, case_id, tmp_path):
    """The executables themselves: exit status 2, one line on stderr, no traceback."""
    _, file, extra, text, _ = next(c for c in CASES if c[0] == case_id)
    module = 'paduav_sim.scenario' if runner == 'headless' else 'paduav_control.nodes.stack'
    proc = subprocess.run([sys.executable, '-m', module] + _argv(tmp_path, file, extra),
                          capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, PYTHONWARNINGS='ignore'))
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and text in lines[0], proc.stderr
    assert 'Traceback' not in proc.stderr + proc.stdout


# ---- the same inputs, fixed, are accepted; integers where numbers are expected


def test_integers_are_numbers_in_both_runners(tmp_path):
    cfg = tmp_path / 'int.yaml'
    cfg.write_text('/**:\n  ros__parameters:\n    gains: {k_p: 1, k_v: 2}\n'
                   '    disturbance: {force: [0, 0, 0]}\n')
    scn = tmp_path / 'int_scn.yaml'
    scn.write_text(CASE1.replace('duration: 25.0', 'duration: 1') +
                   'params: {gains: {k_xi: 3}}\n')
    out = tmp_path / 'h'
    assert headless.main(['--scenario', str(scn), '--config', str(cfg), '--out', str(out),
                          '--no-plots', '--ros-args', '-p', 'gains.k_omega:=6']) == 0
    from paduav_control.core.params import load_params
    eff = load_params(str(out / 'params.yaml'))
    assert (eff.gains.k_p, eff.gains.k_v, eff.gains.k_xi, eff.gains.k_omega) == \
        (1.0, 2.0, 3.0, 6.0)
    opts = stack.build_parser().parse_args(['--scenario', str(scn), '--config', str(cfg),
                                            '--out', str(tmp_path / 's')])
    stack.configure(opts, ['-p', 'gains.k_omega:=6'])
    text = (tmp_path / 's' / 'params.yaml').read_text()
    assert 'k_p: 1.0' in text and 'k_xi: 3.0' in text and 'k_omega: 6.0' in text
    assert load_params(opts.params_file).raw == eff.raw


def test_partial_config_is_the_full_file_with_that_change(tmp_path):
    """A partial --config gives the same run as a full copy of paduav.yaml with that change."""
    from paduav_control.core.params import default_config_path
    full = open(default_config_path(), encoding='utf-8').read()
    shipped = re.search(r'^      k_p: ([0-9.]+) ', full, re.MULTILINE)
    assert shipped and float(shipped.group(1)) != 1.3, 'k_p line of paduav.yaml not found'
    (tmp_path / 'full.yaml').write_text(full.replace(shipped.group(0), '      k_p: 1.3 ', 1))
    (tmp_path / 'part.yaml').write_text('/**:\n  ros__parameters:\n    gains: {k_p: 1.3}\n')
    tables = []
    for name in ('full', 'part'):
        args = ['--scenario', 'case1', '--duration', '2', '--seed', '1', '--no-plots',
                '--config', str(tmp_path / f'{name}.yaml'), '--out', str(tmp_path / name)]
        assert headless.main(args) == 0
        tables.append((tmp_path / name / 'trajectory.csv').read_text())
    assert tables[0] == tables[1]
    base = tmp_path / 'base'
    assert headless.main(['--scenario', 'case1', '--duration', '2', '--seed', '1',
                          '--no-plots', '--out', str(base)]) == 0
    assert (base / 'trajectory.csv').read_text() != tables[0]   # the change did act


def test_outputs_default_directory_stale_files_and_divergence_exit_3(tmp_path, capsys,
                                                                     monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / 'out' / 'case1-baseline'
    out.mkdir(parents=True)
    (out / 'position.png').write_bytes(b'old')
    (out / 'summary.json').write_text('{}')
    (out / 'notes.txt').write_text('mine')
    # the paper's baseline diverges near 90 deg (with the shipped force management it ends
    # 0.5-5 m off without crossing the 5 m divergence bound)
    paper = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                         'config', 'profiles', 'paper.yaml')
    code = headless.main(['--scenario', 'case1', '--controller', 'baseline', '--no-plots',
                          '--config', paper])
    assert code == 3
    text = capsys.readouterr().out
    assert f'wrote {out}' in text and '"diverged": true' in text
    assert not (out / 'position.png').exists()        # stale plot removed (--no-plots)
    assert (out / 'notes.txt').read_text() == 'mine'  # only the run's own outputs
    assert (out / 'trajectory.csv').exists() and (out / 'params.yaml').exists()


# ---- a node started alone checks its parameters against the same schema


def _node(args, timeout=60):
    from stack_support import private_env, require_ros
    require_ros()
    return subprocess.run([sys.executable, '-m', 'paduav_control.nodes.position_controller',
                           '--ros-args'] + args, env=private_env(), capture_output=True,
                          text=True, timeout=timeout)


@pytest.mark.parametrize('args, text', [
    (['-p', 'gains.k_ksi:=1.0'], 'parameter gains.k_ksi (--params-file or -p): unknown key '
                                 '(did you mean gains.k_xi?)'),
    (['-p', 'noise.attitude:=0.1'], 'write noise.attitude_deg'),
    (['-p', 'delays.position:=-1.0'], 'parameter delays.position: must be >= 0 s'),
])
def test_node_alone_refuses_a_bad_parameter_in_one_line(args, text):
    proc = _node(args)
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2, proc.stderr
    assert any(text in line for line in lines), proc.stderr
    assert 'Traceback' not in proc.stderr


def test_node_alone_refuses_an_unknown_key_of_its_params_file(tmp_path):
    bad = tmp_path / 'p.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    gains: {k_pp: 1.0}\n')
    proc = _node(['--params-file', str(bad)])
    assert proc.returncode == 2 and 'did you mean gains.k_p?' in proc.stderr, proc.stderr


def test_node_alone_accepts_an_integer_number():
    """``-p gains.k_p:=1`` (an integer for a number) runs, and the node holds 1.0."""
    from rcl_interfaces.srv import GetParameters
    from stack_support import private_env, Probe, Proc, require_ros
    require_ros()
    env = private_env()
    proc = Proc([sys.executable, '-m', 'paduav_control.nodes.position_controller',
                 '--ros-args', '-p', 'gains.k_p:=1', '-p', 'vehicle.torque_max:=[2, 2, 1]'],
                env)
    probe = Probe(env)
    try:
        client = probe.node.create_client(GetParameters, '/position_controller/get_parameters')
        assert client.wait_for_service(timeout_sec=60.0), proc.text
        future = client.call_async(GetParameters.Request(names=['gains.k_p',
                                                                'vehicle.torque_max']))
        assert probe.spin_until(future.done, 30)
        k_p, torque = future.result().values
        assert k_p.double_value == 1.0 and list(torque.double_array_value) == [2.0, 2.0, 1.0]
        assert proc.proc.poll() is None, proc.text
    finally:
        probe.close()
        proc.kill()

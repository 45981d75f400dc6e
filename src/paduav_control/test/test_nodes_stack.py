"""Unit tests of the ``stack`` runner's command lines and supervisor (no ROS graph).

The supervisor is exercised with small Python child processes standing in for nodes.
"""

import io
import signal
import sys
import time

import pytest

stack = pytest.importorskip('paduav_control.nodes.stack')


@pytest.fixture
def opts(tmp_path):
    config = tmp_path / 'p.yaml'
    config.write_text('/**:\n  ros__parameters:\n    gains: {k_p: 1}\n')

    def make(*args, ros=()):
        o = stack.build_parser().parse_args(['--config', str(config), '--out',
                                             str(tmp_path / 'o'), *args])
        return stack.configure(o, list(ros))
    return make


def test_separate_processes_one_per_node_with_the_shared_configuration(opts, tmp_path):
    o = opts('--scenario', 'case2', '--seed', '4', '--controller', 'baseline',
             ros=['-p', 'gains.k_v:=2', '-r', '/paduav/odom:=/x'])
    cmds = dict(stack.process_commands(o, python='py'))
    assert set(cmds) == {'plant', 'reference', 'position_controller', 'flatness_allocation',
                         'attitude_controller', 'joint_tracker1', 'joint_tracker2'}
    params = str(tmp_path / 'o' / 'params.yaml')
    for name, argv in cmds.items():
        assert argv[:2] == ['py', '-m']
        assert argv[argv.index('--params-file') + 1] == params
        assert f'__node:={name}' in argv and 'use_sim_time:=true' in argv
        assert '/paduav/odom:=/x' in argv
    assert 'subplane:=1' in cmds['joint_tracker1'] and 'subplane:=2' in cmds['joint_tracker2']
    assert 'nodes.plant.seed:=4' in cmds['plant']
    assert f'nodes.plant.out_dir:={tmp_path / "o"}' in cmds['plant']
    run_scenario = tmp_path / 'o' / 'scenario.yaml'
    assert f'reference.scenario:={run_scenario}' in cmds['reference']
    assert f'nodes.plant.scenario:={run_scenario}' in cmds['plant']
    from paduav_control.core.scenarios import load_scenario
    flown = load_scenario(str(run_scenario))
    assert flown['name'] == 'case2' and 'params' not in flown
    # one effective file: the partial --config and the -p values, integers as floats
    from paduav_control.core.params import load_params
    eff = load_params(params)
    assert eff.gains.k_p == 1.0 and eff.gains.k_v == 2.0
    assert eff.raw['nodes']['controller'] == 'baseline'
    assert eff.raw['disturbance'] == load_params().raw['disturbance']   # from paduav.yaml
    assert 'k_p: 1.0' in (tmp_path / 'o' / 'params.yaml').read_text()


def test_the_extensions_reach_every_node_and_a_bad_taper_is_refused_before_any_start(opts,
                                                                                   tmp_path):
    # the shipped extensions are in the file every node reads (no refusal any more)
    from paduav_control.core.params import load_params
    o = opts('--scenario', 'case1', ros=['-p', 'control.integral_gain:=0.2'])
    control = load_params(o.params_file).raw['control']
    assert control['integral_gain'] == 0.2
    assert control['force_management'] and control['thrust_projection']
    # the cross-key rule of control: is checked before a process starts (exit 2 for the CLI)
    from paduav_control.core.schema import ConfigError
    with pytest.raises(ConfigError, match=r'-p: control.force_taper_start_deg \(130 deg\) must be '
                                          r'below'):
        opts('--scenario', 'case1', ros=['-p', 'control.force_taper_start_deg:=130.0'])


def test_composed_ideal_and_recording_options(opts, tmp_path):
    bag = str(tmp_path / 'bag')
    cmds = stack.process_commands(opts('--composed', '--ideal', '--executor', 'events',
                                       '--record', bag), python='py')
    assert len(cmds) == 1 and cmds[0][0] == 'composed'
    argv = cmds[0][1]
    assert argv[2:4] == ['paduav_sim.plant_node', '--composed'] and 'events' in argv
    assert '--record' in argv and 'nodes.plant.ideal:=true' in argv
    for key in stack.DELAY_KEYS:
        assert f'delays.{key}:=0.0' in argv
    procs = dict(stack.process_commands(opts('--record', bag), python='py'))
    assert 'recorder' in procs and '--bag' in procs['recorder']


def _child(code, sleep=0.0):
    return [sys.executable, '-c',
            f'import time, sys; print("hello", flush=True); time.sleep({sleep}); '
            f'sys.exit({code})']


def test_supervisor_forwards_logs_and_returns_the_main_exit_code():
    out = io.StringIO()
    sup = stack.Supervisor([('plant', _child(3, 0.5)), ('other', _child(0, 30))], out=out)
    sup.start()
    assert sup.wait(main='plant') == 3
    assert all(p.poll() is not None for p in sup.procs.values())
    text = out.getvalue()
    assert '[plant] hello' in text and '[other] hello' in text
    assert 'plant finished with exit code 3' in text


def test_supervisor_reports_a_dead_process_and_stops_the_rest():
    out = io.StringIO()
    sup = stack.Supervisor([('plant', _child(0, 30)), ('node', _child(7, 0.2))], out=out)
    sup.start()
    t0 = time.monotonic()
    assert sup.wait(main='plant') == stack.EXIT_NODE_DIED
    assert time.monotonic() - t0 < 20
    assert 'node died with exit code 7' in out.getvalue()
    assert sup.procs['plant'].poll() is not None


def test_supervisor_stops_everything_on_request():
    out = io.StringIO()
    sup = stack.Supervisor([('plant', _child(0, 30)), ('node', _child(0, 30))], out=out)
    sup.start()
    time.sleep(0.3)
    sup.request_stop(signal.SIGINT)
    assert sup.wait() == stack.EXIT_INTERRUPTED
    assert all(p.poll() is not None for p in sup.procs.values())


def test_layout_defaults_lockstep_processes_realtime_direct_with_events(opts):
    lock = opts()
    cmds = stack.process_commands(lock, python='py')
    assert lock.layout == 'processes' and lock.executor == 'single' and len(cmds) == 7
    rt = opts('--mode', 'realtime')
    cmds = stack.process_commands(rt, python='py')
    assert (rt.layout, rt.executor) == ('direct', 'events')
    assert len(cmds) == 1 and cmds[0][0] == 'composed'
    argv = cmds[0][1]
    assert argv[2:4] == ['paduav_sim.plant_node', '--composed'] and '--direct' in argv
    assert argv[argv.index('--executor') + 1] == 'events'
    # explicit choices win
    rt7 = opts('--mode', 'realtime', '--layout', 'processes', '--executor', 'single')
    assert len(stack.process_commands(rt7, python='py')) == 7 and rt7.executor == 'single'
    comp = opts('--mode', 'realtime', '--composed')
    argv = stack.process_commands(comp, python='py')[0][1]
    assert comp.layout == 'composed' and '--direct' not in argv

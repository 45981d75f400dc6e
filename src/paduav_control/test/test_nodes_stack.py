"""Unit tests of the ``stack`` runner's command lines and supervisor (no ROS graph).

The supervisor is exercised with small Python child processes standing in for nodes.
"""

import io
import signal
import sys
import time

import pytest

stack = pytest.importorskip('paduav_control.nodes.stack')


def _opts(*args):
    return stack.build_parser().parse_args(['--config', '/tmp/p.yaml', *args])


def test_separate_processes_one_per_node_with_the_shared_configuration():
    cmds = dict(stack.process_commands(_opts('--scenario', 'case2', '--seed', '4',
                                             '--controller', 'baseline', '--out', '/tmp/o'),
                                       python='py'))
    assert set(cmds) == {'plant', 'reference', 'position_controller', 'flatness_allocation',
                         'attitude_controller', 'joint_tracker1', 'joint_tracker2'}
    for name, argv in cmds.items():
        assert argv[:2] == ['py', '-m']
        assert '--params-file' in argv and '/tmp/p.yaml' in argv
        assert f'__node:={name}' in argv
        assert 'nodes.controller:=baseline' in argv and 'use_sim_time:=true' in argv
    assert 'subplane:=1' in cmds['joint_tracker1'] and 'subplane:=2' in cmds['joint_tracker2']
    assert 'nodes.plant.seed:=4' in cmds['plant']
    assert 'nodes.plant.out_dir:=/tmp/o' in cmds['plant']
    assert 'reference.scenario:=case2' in cmds['reference']


def test_composed_ideal_and_recording_options():
    cmds = stack.process_commands(_opts('--composed', '--ideal', '--executor', 'events',
                                        '--record', '/tmp/bag'), python='py')
    assert len(cmds) == 1 and cmds[0][0] == 'composed'
    argv = cmds[0][1]
    assert argv[2:4] == ['paduav_sim.plant_node', '--composed'] and 'events' in argv
    assert '--record' in argv and 'nodes.plant.ideal:=true' in argv
    for key in stack.DELAY_KEYS:
        assert f'delays.{key}:=0.0' in argv
    procs = dict(stack.process_commands(_opts('--record', '/tmp/bag'), python='py'))
    assert 'recorder' in procs and '--bag' in procs['recorder']


def _child(code, sleep=0.0):
    return [sys.executable, '-c',
            f'import time, sys; print("hello", flush=True); time.sleep({sleep}); '
            f'sys.exit({code})']


def test_supervisor_forwards_logs_and_returns_the_main_exit_code():
    out = io.StringIO()
    sup = stack.Supervisor([('plant', _child(1, 0.5)), ('other', _child(0, 30))], out=out)
    sup.start()
    assert sup.wait(main='plant') == 1
    assert all(p.poll() is not None for p in sup.procs.values())
    text = out.getvalue()
    assert '[plant] hello' in text and '[other] hello' in text
    assert 'plant finished with exit code 1' in text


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


def test_layout_defaults_lockstep_processes_realtime_direct_with_events():
    lock = _opts()
    cmds = stack.process_commands(lock, python='py')
    assert lock.layout == 'processes' and lock.executor == 'single' and len(cmds) == 7
    rt = _opts('--mode', 'realtime')
    cmds = stack.process_commands(rt, python='py')
    assert (rt.layout, rt.executor) == ('direct', 'events')
    assert len(cmds) == 1 and cmds[0][0] == 'composed'
    argv = cmds[0][1]
    assert argv[2:4] == ['paduav_sim.plant_node', '--composed'] and '--direct' in argv
    assert argv[argv.index('--executor') + 1] == 'events'
    # explicit choices win
    rt7 = _opts('--mode', 'realtime', '--layout', 'processes', '--executor', 'single')
    assert len(stack.process_commands(rt7, python='py')) == 7 and rt7.executor == 'single'
    comp = _opts('--mode', 'realtime', '--composed')
    argv = stack.process_commands(comp, python='py')[0][1]
    assert comp.layout == 'composed' and '--direct' not in argv

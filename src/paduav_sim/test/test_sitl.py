"""The SITL glue without ROS: setpoint decoding, step keys, the plant's waiting rule, faults.

``paduav_sim.sitl`` (issue 15, items 2 and 4): what the bridge puts on the wire is what the
flight controller is given (up to float32), the step key of a stamp is the bridge's, a
keep-alive of an older step never replaces a newer setpoint, and a subplane whose autopilot
flies nothing is not waited for. The bridge's lockstep clock is checked here too.
"""

from types import SimpleNamespace

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2
import pytest

from paduav_control.bridge import setpoint as bridge_setpoint
from paduav_control.core.params import load_params
from paduav_control.core.types import SubplaneCommand
from paduav_sim.autopilot.chain import bridge_subplanes
from paduav_sim.autopilot.params import load_autopilot_params
from paduav_sim.sitl import key_ms, setpoint_from_message, SitlAutopilots
from paduav_sim.world import SimWorld


def _command(t=0.005):
    q = np.array([0.1, 0.6, -0.05, 0.79])
    return SubplaneCommand(subplane=1, thrust=12.3, torque=np.array([0.1, 0.2, -0.05]),
                           q_d=q / np.linalg.norm(q), omega_d=np.array([0.3, -0.2, 0.1]), t=t)


def _wire(sp, ms, sysid=1):
    """The bridge's encoding of ``sp`` (as ``stream._setpoint_message``), packed and parsed."""
    mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=191)
    if sp.kind == bridge_setpoint.KIND_ACTUATOR:
        msg = mav.set_actuator_control_target_encode(ms * 1000, 0, sysid, 1,
                                                     [float(c) for c in sp.controls])
    else:
        msg = mav.set_attitude_target_encode(ms, sysid, 1, sp.type_mask,
                                             [float(c) for c in sp.q], *map(float, sp.rates),
                                             float(sp.thrust))
    buf = msg.pack(mav)
    return mavlink2.MAVLink(None).parse_buffer(buf)[0]


@pytest.mark.parametrize('profile', ['attitude_thrust', 'rates_thrust', 'actuator_controls'])
def test_setpoint_from_the_wire_is_the_bridge_setpoint_up_to_float32(profile):
    cfg = bridge_subplanes(load_autopilot_params(), profile)[0]
    sp = bridge_setpoint.encode(_command(), cfg)
    key, got = setpoint_from_message(_wire(sp, 5))
    assert key == 5 and got.kind == sp.kind
    if sp.kind == bridge_setpoint.KIND_ACTUATOR:
        np.testing.assert_allclose(got.controls, sp.controls, rtol=1e-6, atol=1e-7)
    else:
        assert got.type_mask == sp.type_mask
        np.testing.assert_allclose(got.q, sp.q, atol=1e-7)
        np.testing.assert_allclose(got.rates, sp.rates, atol=1e-6)
    assert got.thrust == pytest.approx(sp.thrust, abs=1e-7)


def test_step_key_is_the_bridge_rounding_of_the_stamp():
    """key_ms(t_k in ns) = round(t_k * 1000) as the bridge computes it, for every 5 ms step."""
    for k in list(range(0, 20000, 7)) + [10 ** 6 + 3]:
        ns = k * 5_000_000
        t = ns * 1e-9   # the stamp the bridge reads (sec + 1e-9 nanosec)
        assert key_ms(ns) == int(round(t * 1e3)) & 0xFFFFFFFF


@pytest.fixture
def sitl():
    world = SimWorld(load_params(), seed=0)
    aps = SitlAutopilots(world, [9, 9], 'attitude_thrust')   # sends to nowhere: fed by hand
    yield aps
    aps.close()


def _feed(aps, i, ms):
    cfg = aps.chain.cfgs[i]
    sp = bridge_setpoint.encode(_command(ms / 1000.0), cfg)
    mav = mavlink2.MAVLink(None, srcSystem=i + 1, srcComponent=191)
    msg = mav.set_attitude_target_encode(ms, i + 1, 1, sp.type_mask, [float(c) for c in sp.q],
                                         *map(float, sp.rates), float(sp.thrust))
    aps.sims[i].feed(msg.pack(mav))


def _engage(aps):
    for sim in aps.sims:
        sim.armed = True
        sim.custom_mode = sim.offboard_mode


def test_the_step_waits_for_both_setpoints_and_an_old_key_never_replaces_a_new_one(sitl):
    for i in (0, 1):
        _feed(sitl, i, 0)
    sitl.poll()
    assert not sitl.ready(0)             # not armed / in OFFBOARD yet
    _engage(sitl)
    assert sitl.ready(0)
    sitl.command(None, None)             # step 0 applied: flying, the flight controllers fed
    assert sitl.flying and sitl.flown == [1, 1]
    sitl.world.advance(0.005)
    _feed(sitl, 0, 5)
    sitl.poll()
    assert not sitl.ready(5_000_000)     # subplane 2's setpoint of the step is missing
    _feed(sitl, 1, 5)
    _feed(sitl, 1, 0)                    # a late keep-alive of step 0
    sitl.poll()
    assert sitl.keys == [5, 5] and sitl.ready(5_000_000)


def test_a_subplane_that_flies_nothing_is_not_waited_for(sitl):
    _engage(sitl)
    for i in (0, 1):
        _feed(sitl, i, 0)
    sitl.poll()
    sitl.command(None, None)
    sitl.schedule_fault('mode_change', 1, 0.005)
    sitl.advance(0.005)                  # the fault is injected at the end of the step
    assert sitl.fault_done == pytest.approx(0.005)
    assert sitl.sims[0].mode == 'POSCTL' and not sitl.waits_for(0) and sitl.waits_for(1)
    _feed(sitl, 1, 5)
    sitl.poll()
    assert sitl.ready(5_000_000)         # subplane 1 no longer holds the step back
    sitl.command(None, None)
    assert sitl.not_flown[0] == 1 and sitl.flown[1] == 2
    sitl.released[1] = True              # the bridge said it stopped streaming to it
    assert sitl.ready(10_000_000)
    with pytest.raises(ValueError):
        sitl.schedule_fault('explode', 1, 1.0)


def test_lockstep_clock_is_wall_time_then_sim_time_and_never_goes_back():
    from paduav_control.nodes.bridge_runtime import LockstepClock
    sim = SimpleNamespace(ns=0)
    wall = SimpleNamespace(t=100.0)
    ros = SimpleNamespace(now=lambda: SimpleNamespace(nanoseconds=sim.ns))
    clock = LockstepClock(ros, steady=lambda: wall.t)
    assert clock() == 100.0
    wall.t = 103.0
    assert clock() == 103.0              # before the flight: the wall clock
    sim.ns, wall.t = 5_000_000, 104.0
    start = clock()
    assert start == 104.0                # continuous at the switch
    wall.t = 110.0
    assert clock() == start              # the simulation waits: so does the bridge
    sim.ns = 10_000_000
    assert clock() == pytest.approx(start + 0.005)
    sim.ns = 0                           # a late /clock of step 0
    assert clock() == pytest.approx(start + 0.005)

"""Flat-output reference generators (Problem 1): y_1,d = (p_d, theta_d, psi_d) with derivatives.

ROS-free. A :class:`FlatTrajectory` combines a position profile with pitch and yaw profiles and
samples a :class:`FlatReference` with analytic derivatives: position up to jerk, angles up to
the second derivative. Every derivative is the exact derivative of the value (tests compare
them with finite differences). Profiles:

- position: hold, horizontal circle, or one 1-D profile per axis (:class:`AxesPosition`);
- 1-D profiles (an axis, pitch or yaw): constant, or piecewise :class:`Segments` of hold,
  linear ramp with quintic blends, and quintic smooth step;
- :class:`WaypointTrajectory`: minimum-snap (degree 7) or minimum-jerk (degree 5) polynomials
  through waypoints of position, pitch and yaw, time-scaled to velocity and acceleration
  limits;
- :class:`CsvTrajectory`: playback of a CSV of flat outputs through a quintic spline.

Angles are not wrapped: a pitch or yaw profile may turn several times.

Profiles used by the paper's Section 5:

- case 1: position held, pitch from 0 to pi/2 by a quintic smooth step (zero rate and
  acceleration at both ends), then held;
- case 2: the same pitch and yaw while the position follows a horizontal circle.

The code: :mod:`paduav_control.core.reference_profiles` (the analytic profiles: angles,
position hold, circle, segments), :mod:`paduav_control.core.reference_waypoints` (waypoint
splines, CSV playback); this module combines them (:class:`FlatTrajectory`, :func:`hold`),
builds one from a scenario (:func:`from_config`) and re-exports their names.
"""

import os

from .reference_profiles import (  # noqa: F401 - re-exported: the reference API
    _smoothstep,
    AngleProfile,
    AngleRamp,
    AxesPosition,
    Circle,
    Constant1D,
    ConstantAngle,
    HoldPosition,
    ReferenceError,
    Segments,
)
from .reference_waypoints import CsvTrajectory, PolynomialSpline, read_flat_csv, WaypointTrajectory  # noqa: F401 - re-exported
from .types import FlatReference


class FlatTrajectory:
    """Flat-output reference: position profile plus pitch and yaw profiles.

    Parameters
    ----------
    position : callable t -> (p, v, a, j)
    pitch, yaw : callable t -> (angle, rate, acceleration)
    """

    def __init__(self, position, pitch=None, yaw=None):
        self.position = position
        self.pitch = pitch or ConstantAngle(0.0)
        self.yaw = yaw or ConstantAngle(0.0)

    def sample(self, t):
        """:class:`FlatReference` at time ``t`` [s]."""
        p, v, a, j = self.position(t)
        th, thd, thdd = self.pitch(t)
        ps, psd, psdd = self.yaw(t)
        return FlatReference(p=p, v=v, a=a, j=j, theta=th, theta_dot=thd, theta_ddot=thdd,
                             psi=ps, psi_dot=psd, psi_ddot=psdd, t=float(t))

    __call__ = sample


def hold(p, theta=0.0, psi=0.0):
    """Hover reference: constant position ``p`` [m], pitch ``theta`` and yaw ``psi`` [rad]."""
    return FlatTrajectory(HoldPosition(p), ConstantAngle(theta), ConstantAngle(psi))


# --------------------------------------------------------------------------------------------
# From a validated scenario ``reference:`` mapping (paduav_control.core.schema)
# --------------------------------------------------------------------------------------------
def _profile(cfg, path):
    if cfg['type'] == 'constant':
        return Constant1D(cfg['value'])
    segs = []
    for i, seg in enumerate(cfg['segments']):
        kind = seg['type']
        if kind == 'hold':
            segs.append(('hold', seg['duration']))
        elif kind == 'step':
            segs.append(('step', seg['duration'], seg['to']))
        else:
            blend = seg.get('blend')
            segs.append(('ramp', seg['duration'], seg['to'],
                         0.25 * seg['duration'] if blend is None else blend))
        try:
            Segments(cfg['start'], segs)
        except ReferenceError as exc:
            raise ReferenceError(f'{path}.segments[{i}]: {exc}') from None
    return Segments(cfg['start'], segs)


def _angle_profile(cfg, path):
    if cfg['type'] == 'constant':
        return ConstantAngle(cfg['value'])
    return AngleProfile(_profile(cfg, path))


def from_config(cfg, base_dir=None, path='reference'):
    """Build a :class:`FlatTrajectory` from a validated ``reference:`` mapping (radians).

    ``cfg`` is the output of :func:`paduav_control.core.schema.validate` with
    :data:`~paduav_control.core.scenario_schema.SCENARIO_SCHEMA` (docs/scenarios.md); ``base_dir``
    resolves a relative CSV path. Raises :class:`ReferenceError` naming the key.
    """
    if 'waypoints' in cfg:
        w = cfg['waypoints']
        pts = [list(p['p']) + [p['pitch'], p['yaw']] for p in w['points']]
        try:
            traj = WaypointTrajectory(pts, w['method'], w['t0'], w['max_velocity'],
                                      w['max_acceleration'], w['max_angular_rate'],
                                      w['max_angular_acceleration'])
        except ReferenceError as exc:
            raise ReferenceError(f'{path}.waypoints: {exc}') from None
        return FlatTrajectory(traj.position, traj.angle(0), traj.angle(1))
    if 'csv' in cfg:
        file = cfg['csv']['file']
        if base_dir and not os.path.isabs(file):
            file = os.path.join(base_dir, file)
        try:
            traj = CsvTrajectory(file)
        except ReferenceError as exc:
            raise ReferenceError(f'{path}.csv.file: {exc}') from None
        return FlatTrajectory(traj.position, traj.angle(0), traj.angle(1))
    pos = cfg['position']
    if pos['type'] == 'hold':
        position = HoldPosition(pos['p'])
    elif pos['type'] == 'circle':
        position = Circle(pos['center'], pos['radius'], pos['period'], pos['t0'],
                          pos['spinup'])
    else:
        position = AxesPosition(*(_profile(pos[a], f'{path}.position.{a}') for a in 'xyz'))
    return FlatTrajectory(position, _angle_profile(cfg['pitch'], f'{path}.pitch'),
                          _angle_profile(cfg['yaw'], f'{path}.yaw'))

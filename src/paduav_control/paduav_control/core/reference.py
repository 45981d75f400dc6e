"""Flat-output reference generators (Problem 1): y_1,d = (p_d, theta_d, psi_d) with derivatives.

ROS-free. A :class:`FlatTrajectory` combines a position profile (hold or circle) with pitch and
yaw profiles (constant or a smooth ramp) and samples a :class:`FlatReference` with analytic
derivatives: position up to jerk, angles up to the second derivative.

Profiles used by the paper's Section 5:

- case 1: position held, pitch from 0 to pi/2 by a quintic smooth step (zero rate and
  acceleration at both ends), then held;
- case 2: the same pitch and yaw while the position follows a horizontal circle.
"""

import math

import numpy as np

from .types import FlatReference


def _smoothstep(x):
    """Quintic smooth step s(x) = 10x^3 - 15x^4 + 6x^5 and its first three derivatives in x."""
    if x <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    if x >= 1.0:
        return 1.0, 0.0, 0.0, 0.0
    x2 = x * x
    return (x2 * x * (10.0 - 15.0 * x + 6.0 * x2), 30.0 * x2 * (1.0 - x) ** 2,
            60.0 * x * (1.0 - 3.0 * x + 2.0 * x2), 60.0 * (1.0 - 6.0 * x + 6.0 * x2))


class ConstantAngle:
    """A constant angle [rad]."""

    def __init__(self, value=0.0):
        self.value = float(value)

    def __call__(self, t):
        """Return (angle [rad], rate [rad/s], acceleration [rad/s^2]) at ``t`` [s]."""
        return self.value, 0.0, 0.0


class AngleRamp:
    """Quintic smooth step of an angle from ``start`` to ``end`` [rad] over ``[t0, t0 + T]``."""

    def __init__(self, start, end, t0, duration):
        if not duration > 0.0:
            raise ValueError(f'ramp duration must be > 0 s, got {duration!r}')
        self.start, self.end = float(start), float(end)
        self.t0, self.duration = float(t0), float(duration)

    def __call__(self, t):
        """Return (angle [rad], rate [rad/s], acceleration [rad/s^2]) at ``t`` [s]."""
        s, ds, dds, _ = _smoothstep((t - self.t0) / self.duration)
        span = self.end - self.start
        return (self.start + span * s, span * ds / self.duration,
                span * dds / self.duration ** 2)


class HoldPosition:
    """Constant position ``p`` (3,) [m, world]."""

    def __init__(self, p):
        self.p = np.asarray(p, dtype=float).reshape(3)

    def __call__(self, t):
        """Return (p, v, a, j), each (3,), at ``t`` [s]."""
        z = np.zeros(3)
        return self.p.copy(), z, z.copy(), z.copy()


class Circle:
    """Horizontal circle ``c + r (cos phi, sin phi, 0)`` [m, world], counter-clockwise.

    The phase spins up smoothly: ``phi_dot = w s((t - t0) / T_b)`` with the quintic smooth step
    ``s`` over the spin-up time ``T_b`` (``w = 2 pi / period``), so the reference starts at rest
    at ``c + (r, 0, 0)`` with zero acceleration and has continuous jerk. ``T_b = 0`` starts at
    full speed.

    Derivatives with ``T = (-sin phi, cos phi, 0)``, ``N = (cos phi, sin phi, 0)``:
    ``v = r phi' T``, ``a = r phi'' T - r phi'^2 N``,
    ``j = r (phi''' - phi'^3) T - 3 r phi' phi'' N``.
    """

    def __init__(self, center, radius, period, t0=0.0, spinup=0.0):
        if not (radius > 0.0 and period > 0.0 and spinup >= 0.0):
            raise ValueError('circle: radius and period must be > 0, spinup >= 0')
        self.center = np.asarray(center, dtype=float).reshape(3)
        self.radius = float(radius)
        self.rate = 2.0 * math.pi / float(period)
        self.t0 = float(t0)
        self.spinup = float(spinup)

    def phase(self, t):
        """Return (phi, phi', phi'', phi''') at ``t`` [rad, rad/s, rad/s^2, rad/s^3]."""
        tau = t - self.t0
        w, tb = self.rate, self.spinup
        if tau <= 0.0:
            return 0.0, 0.0, 0.0, 0.0
        if tb > 0.0 and tau < tb:
            x = tau / tb
            s, ds, dds, _ = _smoothstep(x)
            integral = x ** 4 * (2.5 - 3.0 * x + x * x)
            return w * tb * integral, w * s, w * ds / tb, w * dds / tb ** 2
        return w * (tau - 0.5 * tb), w, 0.0, 0.0

    def __call__(self, t):
        """Return (p, v, a, j), each (3,), at ``t`` [s]."""
        phi, d1, d2, d3 = self.phase(t)
        r = self.radius
        c, s = math.cos(phi), math.sin(phi)
        tan = np.array([-s, c, 0.0])
        nor = np.array([c, s, 0.0])
        p = self.center + r * nor
        v = r * d1 * tan
        a = r * d2 * tan - r * d1 * d1 * nor
        j = r * (d3 - d1 ** 3) * tan - 3.0 * r * d1 * d2 * nor
        return p, v, a, j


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


def _angle(cfg, name):
    if cfg is None:
        return ConstantAngle(0.0)
    if isinstance(cfg, (int, float)):
        return ConstantAngle(cfg)
    kind = cfg.get('type', 'constant')
    if kind == 'constant':
        return ConstantAngle(cfg.get('value', 0.0))
    if kind == 'ramp':
        return AngleRamp(cfg.get('start', 0.0), cfg['end'], cfg.get('t0', 0.0), cfg['duration'])
    raise ValueError(f'{name}.type: unknown {kind!r} (constant, ramp)')


def from_config(cfg):
    """Build a :class:`FlatTrajectory` from a scenario's ``reference:`` mapping (radians).

    ``position: {type: hold, p: [x, y, z]}`` or
    ``position: {type: circle, center: [...], radius: m, period: s, t0: s, spinup: s}``;
    ``pitch`` / ``yaw``: ``{type: constant, value: rad}`` or
    ``{type: ramp, start: rad, end: rad, t0: s, duration: s}`` (``_deg`` keys are converted on
    load by :func:`paduav_control.core.params.convert_degrees`).
    """
    pos = cfg.get('position', {'type': 'hold', 'p': [0.0, 0.0, 0.0]})
    kind = pos.get('type', 'hold')
    if kind == 'hold':
        position = HoldPosition(pos.get('p', [0.0, 0.0, 0.0]))
    elif kind == 'circle':
        position = Circle(pos.get('center', [0.0, 0.0, 0.0]), pos['radius'], pos['period'],
                          pos.get('t0', 0.0), pos.get('spinup', 0.0))
    else:
        raise ValueError(f'position.type: unknown {kind!r} (hold, circle)')
    return FlatTrajectory(position, _angle(cfg.get('pitch'), 'pitch'),
                          _angle(cfg.get('yaw'), 'yaw'))

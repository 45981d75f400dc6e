"""Quad-X control allocation of one subplane, as PX4's control_allocator does it (FRD frame).

Sources (PX4-Autopilot, v1.14 layout):

- ``src/modules/control_allocator/ActuatorEffectiveness/ActuatorEffectivenessRotors.cpp``,
  ``computeEffectivenessMatrix``: rotor ``i`` at ``r_i`` (FRD) with thrust axis ``a = (0, 0, -1)``
  and thrust coefficient ``ct`` gives the effectiveness column ``[ct r_i x a - ct km_i a ;
  ct a]`` (moments over thrusts; ``km_i > 0`` for a counter-clockwise rotor seen from above).
  Here ``ct`` is the rotor's full-scale thrust [N], so the matrix is physical:
  ``B @ u = (torque [N m], force [N])`` for motor commands ``u`` in [0, 1].
- ``ControlAllocation/ControlAllocationPseudoInverse.cpp``: the mix is the pseudo-inverse of
  ``B``, normalised (``updateControlAllocationMatrixScale``): roll and pitch columns share the
  scale ``sqrt(max(|m_roll|^2, |m_pitch|^2) / (n / 2))``, yaw is scaled by its column's largest
  entry, thrust by the mean norm of the rotors' thrust rows. A normalised torque of 1 therefore
  moves each motor by 1/sqrt(2) in roll/pitch and by 1 in yaw for a symmetric quad-X, the same
  scales as the legacy ``quad_x`` table of PX4 <= 1.13 (``src/lib/mixer/MultirotorMixer``),
  which is what SET_ACTUATOR_CONTROL_TARGET's controls[0..3] drove.
- ``ControlAllocation/ControlAllocationSequentialDesaturation.cpp``: ``mixAirmodeDisabled``
  (MC_AIRMODE 0: thrust may only be reduced to unsaturate, then roll and pitch are scaled,
  then yaw is mixed with 15 % headroom above full scale and thrust reduced again),
  ``mixAirmodeRP`` (1: thrust moves both ways for roll/pitch), ``mixAirmodeRPY`` (2: yaw too);
  each step is ``desaturateActuators`` (two passes of ``computeDesaturationGain``).
  Finally the commands are clipped to [0, 1] and the achieved control is ``B u``; the
  difference from the setpoint (unallocated torque) is the saturation feedback the rate loop
  uses for its anti-windup (``MulticopterRateControl::Run``).

Rotor order and spin directions are PX4's generic quad-X (airframe 4001): 0 front right CCW,
1 rear left CCW, 2 front left CW, 3 rear right CW.
"""

import math

import numpy as np

_EPS = 1.1920929e-07   # FLT_EPSILON, as in computeDesaturationGain

#: (x sign, y sign, spin: +1 CCW / -1 CW) of PX4's quad-X rotors 0..3 (FRD).
QUAD_X_LAYOUT = ((1.0, 1.0, 1.0), (-1.0, -1.0, 1.0), (1.0, -1.0, -1.0), (-1.0, 1.0, -1.0))


class QuadXMixer:
    """Allocation and forward map of a quad-X subplane.

    Parameters
    ----------
    arm_length : float
        Rotor centre to frame centre [m] (each rotor at ``(+-L/sqrt2, +-L/sqrt2, 0)`` FRD).
    rotor_thrust_max : float
        Thrust of one rotor at command 1 [N].
    moment_ratio : float
        ``k_m`` [m]: yaw moment per unit rotor thrust.
    airmode : int
        MC_AIRMODE: 0 disabled, 1 roll/pitch, 2 roll/pitch/yaw.
    """

    def __init__(self, arm_length, rotor_thrust_max, moment_ratio, airmode=0):
        if not (arm_length > 0.0 and rotor_thrust_max > 0.0 and moment_ratio > 0.0):
            raise ValueError('arm_length, rotor_thrust_max and moment_ratio must be > 0')
        if airmode not in (0, 1, 2):
            raise ValueError(f'airmode must be 0, 1 or 2, got {airmode!r}')
        self.airmode = int(airmode)
        d = arm_length / math.sqrt(2.0)
        ct = float(rotor_thrust_max)
        self.rotor_thrust_max = ct
        self.positions = np.array([[sx * d, sy * d, 0.0] for sx, sy, _ in QUAD_X_LAYOUT])
        self.moment_ratios = np.array([spin * moment_ratio for _, _, spin in QUAD_X_LAYOUT])
        axis = np.array([0.0, 0.0, -1.0])
        B = np.zeros((6, 4))
        for i in range(4):
            B[0:3, i] = ct * np.cross(self.positions[i], axis) - ct * self.moment_ratios[i] * axis
            B[3:6, i] = ct * axis
        self.effectiveness = B
        mix = np.linalg.pinv(B)
        n = 4
        scale = np.ones(6)
        scale[0] = scale[1] = math.sqrt(max(mix[:, 0] @ mix[:, 0], mix[:, 1] @ mix[:, 1])
                                        / (n / 2.0))
        scale[2] = mix[:, 2].max()
        scale[3:6] = np.mean(np.linalg.norm(mix[:, 3:6], axis=1))
        mix = mix / scale
        mix[np.abs(mix) < 1e-3] = 0.0
        self.mix = mix
        #: (6,) physical control per unit normalised control: [N m] x3 then [N] x3
        self.scale = scale
        self.torque_per_unit = 1.0 / scale[0:3]
        self.thrust_per_unit = 1.0 / scale[5]
        # plain-float forms for allocate(): mix columns roll, pitch, yaw, thrust_z, and the
        # normalised achieved-torque rows scale * B
        self._cols = [mix[:, j].tolist() for j in (0, 1, 2, 5)]
        self._achieved = (scale[0:3, None] * B[0:3]).tolist()

    # ----------------------------------------------------------------- allocation
    @staticmethod
    def _gain(vec, u, umax):
        """``computeDesaturationGain``: the move along ``vec`` that best unsaturates ``u``.

        ``u`` in [0, ``umax``] is the admissible range (lists of 4 floats).
        """
        k_min = k_max = 0.0
        for v, x in zip(vec, u):
            if abs(v) < _EPS:
                continue
            if x < 0.0:
                k = -x / v
                k_min, k_max = min(k_min, k), max(k_max, k)
            if x > umax:
                k = (umax - x) / v
                k_min, k_max = min(k_min, k), max(k_max, k)
        return k_min + k_max

    def _desaturate(self, u, vec, umax=1.0, increase_only=False):
        """``desaturateActuators``: two passes (full, then half) along ``vec``; returns u."""
        gain = self._gain(vec, u, umax)
        if increase_only and gain < 0.0:
            return u
        u = [x + gain * v for x, v in zip(u, vec)]
        gain = 0.5 * self._gain(vec, u, umax)
        return [x + gain * v for x, v in zip(u, vec)]

    def allocate(self, torque_n, thrust_n):
        """Motor commands for a normalised torque and collective thrust.

        Parameters
        ----------
        torque_n : (3,) normalised torque setpoint [-; FRD roll, pitch, yaw], nominally [-1, 1]
        thrust_n : float, normalised collective thrust [0, 1] (``-thrust_body[2]``)

        Returns
        -------
        u : list of 4 motor commands in [0, 1]
        unallocated : list of 3, normalised torque setpoint minus the achieved one
            (the rate loop's anti-windup input)
        """
        r, p, y = float(torque_n[0]), float(torque_n[1]), float(torque_n[2])
        tz = -float(thrust_n)
        roll, pitch, yaw, thrust_z = self._cols
        base = [a * r + b * p + c * tz for a, b, c in zip(roll, pitch, thrust_z)]
        if self.airmode == 2:
            u = [x + c * y for x, c in zip(base, yaw)]
            u = self._desaturate(u, thrust_z)
            u = self._desaturate(u, yaw)
        else:
            u = base
            if self.airmode == 1:
                u = self._desaturate(u, thrust_z)
            else:
                u = self._desaturate(u, thrust_z, increase_only=True)
                u = self._desaturate(u, roll)
                u = self._desaturate(u, pitch)
            # mixYaw: yaw added, unsaturated with 15 % headroom above full scale, then thrust
            # reduced only
            u = [x + c * y for x, c in zip(u, yaw)]
            u = self._desaturate(u, yaw, umax=1.15)
            u = self._desaturate(u, thrust_z, increase_only=True)
        u = [min(max(x, 0.0), 1.0) for x in u]
        achieved = self._achieved
        return u, [t - sum(a * x for a, x in zip(row, u)) for t, row in zip((r, p, y), achieved)]

    # ----------------------------------------------------------------- forward map
    def forward(self, rotor_thrusts):
        """Collective thrust [N] and torque [N m, FRD] of the four rotor thrusts [N].

        The physical map ``B @ (T / ct)``: thrust along -z FRD (returned as a positive
        magnitude), torque from the rotor positions and the yaw moment ``k_m T``.
        """
        w = self.effectiveness @ (np.asarray(rotor_thrusts, dtype=float) / self.rotor_thrust_max)
        return -float(w[5]), w[0:3]

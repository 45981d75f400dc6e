"""Options of the controller extensions beyond the paper (``control:`` in config/paduav.yaml).

The keys, units and ranges are declared once, in ``core.schema.CONTROL``; this dataclass is the
validated section as the controller uses it. Each option has the paper's behaviour one setting
away (:func:`paper`: integral gain 0, force management, thrust projection and the torque
split's priority and measured joint angles off). The shipped
file holds the defaults chosen for real hardware; ``config/profiles/paper.yaml`` sets them (and
the paper's joint and attitude gains) back. Derivations: docs/conventions.md, "Beyond the
paper".
"""

from dataclasses import dataclass, fields, replace
import math


def taper_rule_error(start, end):
    """The one cross-key rule of ``control``: the force taper starts below its end.

    Parameters
    ----------
    start, end : float, ``force_taper_start`` and ``force_taper_end`` [rad]

    Returns
    -------
    str or None
        ``None`` when ``start < end``, else the reason, in the degrees the keys are written in.
    """
    if start < end:
        return None
    return (f'control.force_taper_start_deg ({math.degrees(start):g} deg) must be below '
            f'control.force_taper_end_deg ({math.degrees(end):g} deg)')


@dataclass(frozen=True)
class ControlOptions:
    """The extensions' settings (radians and SI; ranges in ``core.schema.CONTROL``).

    Attributes
    ----------
    integral_gain : float, k_i [1/s^3] >= 0 of the position integral (0: the paper's eq. 55)
    integral_force_max : float, bound of the integral force per world axis [N]
    integral_error_clip : float, clip of the integrated position error per axis [m]
    integral_hold_error : float, attitude error [rad] above which integration is frozen
    force_management : bool, project the desired force onto the measured body x-z plane and
        taper it with the attitude error (core.force_management)
    force_taper_start, force_taper_end : float, taper start and end [rad], start < end
    force_taper_min : float, scale at and beyond force_taper_end [-], in [0, 1]
    thrust_projection : bool, each thrust times max(0, cos(beta - beta_d))
    torque_priority : bool, eq. 63 within the subplane torque limits, roll before yaw
        (core.torque_split)
    torque_at_measured_joints : bool, eq. 63 at the measured joint angles instead of beta_d
    """

    integral_gain: float
    integral_force_max: float
    integral_error_clip: float
    integral_hold_error: float
    force_management: bool
    force_taper_start: float
    force_taper_end: float
    force_taper_min: float
    thrust_projection: bool
    torque_priority: bool
    torque_at_measured_joints: bool

    def __post_init__(self):
        reason = taper_rule_error(self.force_taper_start, self.force_taper_end)
        if reason is not None:
            raise ValueError(reason)

    @classmethod
    def from_tree(cls, tree):
        """Options from a validated parameter tree's ``control`` mapping (``PaduavParams.raw``).

        Raises
        ------
        ValueError
            When the start of the taper is not below its end (the one cross-key rule).
        """
        section = tree['control']
        return cls(**{f.name: section[f.name] for f in fields(cls)})


def paper(options):
    """``options`` with every extension off: the paper's controller (eqs. 31-35, 55, 64)."""
    return replace(options, integral_gain=0.0, force_management=False, thrust_projection=False,
                   torque_priority=False, torque_at_measured_joints=False)

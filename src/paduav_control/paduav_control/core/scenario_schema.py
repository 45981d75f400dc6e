"""The schema of the scenario files: ``config/scenarios/*.yaml`` (``docs/scenarios.md``).

Every key of a scenario file is one :class:`~paduav_control.core.validation.Key` here; the
``params:`` and ``plant:`` blocks are the parameter file's sections
(:data:`paduav_control.core.schema.PARAMS_SCHEMA`, partial).
"""

from .schema import PARAMS_SCHEMA, PLANT_SCHEMA, STREAMS
from .validation import (
    _nonneg,
    _pos,
    _show,
    ConfigError,
    FLOAT,
    INT,
    Key,
    ListOf,
    Section,
    STR,
    STRS,
    validate,
    Variant,
    VEC,
    where,
)


# --------------------------------------------------------------------------------------------
# The scenario files: config/scenarios/*.yaml (docs/scenarios.md)
# --------------------------------------------------------------------------------------------
def _time(doc, optional=False):
    return Key(FLOAT, 's', doc, 0.0, optional=optional, default=0.0 if optional else None)


def _profile(angle):
    """A 1-D profile of one axis: constant or piecewise segments (angles in degrees)."""
    unit = 'rad' if angle else 'm'
    value = Key(FLOAT, unit, 'value', deg=angle)
    segment = Variant({
        'hold': {'duration': _pos('s', 'time the value is held')},
        'ramp': {'duration': _pos('s', 'time of the ramp, blends included'),
                 'to': Key(FLOAT, unit, 'value at the end', deg=angle),
                 'blend': _pos('s', 'quintic blend at each end (default: duration / 4)',
                               optional=True)},
        'step': {'duration': _pos('s', 'rise time of the smooth (quintic) step'),
                 'to': Key(FLOAT, unit, 'value at the end', deg=angle)},
    })
    return Variant({
        'constant': {'value': value},
        'segments': {'start': Key(FLOAT, unit, 'value at t = 0', deg=angle),
                     'segments': ListOf(segment)},
    })


_VEC3 = Key(VEC, 'm', 'position [x, y, z] (world ENU)', length=3)

POSITION = Variant({
    'hold': {'p': _VEC3},
    'circle': {'center': _VEC3, 'radius': _pos('m', 'radius'), 'period': _pos('s', 'period'),
               't0': _time('start time', optional=True),
               'spinup': _nonneg('s', 'smooth spin-up time', optional=True, default=0.0)},
    'axes': {'x': _profile(False), 'y': _profile(False), 'z': _profile(False)},
})

WAYPOINTS = {
    'method': Key(STR, '', 'polynomial order', choices=('minimum_snap', 'minimum_jerk')),
    't0': _time('time of the first waypoint', optional=True),
    'max_velocity': _pos('m/s', 'limit of |v|'),
    'max_acceleration': _pos('m/s^2', 'limit of |a|'),
    'max_angular_rate': _pos('rad/s', 'limit of |pitch rate| and |yaw rate|', deg=True),
    'max_angular_acceleration': _pos('rad/s^2', 'limit of the pitch and yaw accelerations',
                                     deg=True),
    'points': ListOf({'p': _VEC3, 'pitch': Key(FLOAT, 'rad', 'pitch', deg=True),
                      'yaw': Key(FLOAT, 'rad', 'yaw', deg=True)}, min_length=2),
}

def _reference(value, source, path, partial=False):
    """``reference:``: position + pitch + yaw profiles, or ``waypoints``, or ``csv``."""
    if not isinstance(value, dict):
        raise ConfigError(f'{where(source, path)}: expected a mapping, got {_show(value)}')
    if 'waypoints' in value or 'csv' in value:
        forms = [k for k in ('waypoints', 'csv', 'position', 'pitch', 'yaw') if k in value]
        if len(forms) > 1:
            raise ConfigError(f'{where(source, path)}: give one of waypoints, csv or '
                              f'position/pitch/yaw, not {" and ".join(forms)}')
        if 'waypoints' in value:
            return validate(value, {'waypoints': WAYPOINTS}, source, path)
        return validate(value, {'csv': {'file': Key(STR, '', 'CSV of t, x, y, z, pitch_deg, '
                                                    'yaw_deg (relative to the scenario)')}},
                        source, path)
    return validate(value, {'position': POSITION, 'pitch': _profile(True),
                            'yaw': _profile(True)}, source, path)


REFERENCE = _reference

EVENT = Variant({
    'gust': {'shape': Key(STR, '', 'step or 1-cosine', choices=('step', 'one_cosine')),
             't0': _time('start'), 'duration': _pos('s', 'length of the gust'),
             'force': Key(VEC, 'N', 'peak force (world) at the body centre', length=3),
             'torque': Key(VEC, 'N m', 'peak torque (body)', length=3, optional=True,
                           default=[0.0, 0.0, 0.0])},
    'thrust_loss': {'t0': _time('start'),
                    'subplane': Key(INT, '', 'subplane whose rotor group loses thrust', 1, 2),
                    'factor': Key(FLOAT, '', 'remaining fraction of its thrust and torque',
                                  0.0, 1.0),
                    'duration': _pos('s', 'length (default: until the end)', optional=True)},
    'sensor_dropout': {'t0': _time('start'), 'duration': _pos('s', 'length'),
                       'streams': Key(STRS, '', 'streams that hold their last sample',
                                      choices=STREAMS)},
})

INITIAL = {
    'p': _VEC3,
    'v': Key(VEC, 'm/s', 'velocity (world)', length=3, optional=True, default=[0.0] * 3),
    'roll': Key(FLOAT, 'rad', 'ZYX roll', deg=True, optional=True, default=0.0),
    'pitch': Key(FLOAT, 'rad', 'ZYX pitch', deg=True, optional=True, default=0.0),
    'yaw': Key(FLOAT, 'rad', 'ZYX yaw', deg=True, optional=True, default=0.0),
    'omega': Key(VEC, 'rad/s', 'angular velocity (body)', length=3, optional=True,
                 default=[0.0] * 3),
    'beta': Key(VEC, 'rad', 'joint angles beta_1, beta_2', length=2, deg=True, optional=True,
                default=[0.0, 0.0]),
    'beta_dot': Key(VEC, 'rad/s', 'joint rates', length=2, optional=True, default=[0.0, 0.0]),
}

#: The schema of a scenario file.
SCENARIO_SCHEMA = {
    'name': Key(STR, '', 'name of the run (default: the file name)', optional=True),
    'duration': _pos('s', 'simulated time'),
    'initial': INITIAL,
    'reference': REFERENCE,
    'params': Section(PARAMS_SCHEMA, optional=True, partial=True),
    'plant': Section(PLANT_SCHEMA, optional=True, partial=True),
    'events': ListOf(EVENT, min_length=0, optional=True),
}

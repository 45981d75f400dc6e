"""Campaign metrics: what each run is scored on, computed from a run's table, and the criteria.

:data:`METRICS` names every metric with its unit and meaning (``docs/campaigns.md``);
:func:`metrics_from_run` computes them from :func:`paduav_sim.scenario.run`'s summary and
table; :func:`evaluate` applies a group's criteria to them.
"""

import math

import numpy as np

# metric -> (unit, meaning). Final-window metrics are the maximum over the last
# `metrics.final_window` seconds; they are NaN for a diverged run (which fails every bound).
METRICS = {
    'diverged': ('-', 'the run stopped: non-finite state, or |p - p_d| above '
                      'sim.divergence_position_error'),
    'final_position_error': ('m', 'max |p - p_d| over the final window'),
    'final_x_axis_error_deg': ('deg', 'max body-x axis error against the reference pitch and '
                                      'yaw over the final window'),
    'final_attitude_error_deg': ('deg', "max geodesic error to the controller's R_0,d over "
                                        'the final window'),
    'rms_position_error': ('m', 'RMS of |p - p_d| over the run'),
    'max_position_error': ('m', 'max |p - p_d| over the run: the ball the position stays in'),
    'max_x_axis_error_deg': ('deg', 'max body-x axis error over the run'),
    'max_attitude_error_deg': ('deg', 'max geodesic error to R_0,d over the run'),
    'recovery_time': ('s', 'time after which the attitude error (metrics.recovery_attitude: '
                           "to the controller's R_0,d, or to the reference Rz(psi) Ry(theta)) "
                           'stays below metrics.recovery_attitude_bound_deg (0 if it always '
                           'did, inf if it never settles or the run diverged)'),
    'max_thrust': ('N', 'max thrust command held by the plant'),
    'joint_torque_saturation': ('-', 'fraction of steps with a joint torque tau_iy at the '
                                     "plant's limit"),
    'controller_errors': ('-', 'steps where the controller raised (last command held)'),
}
BOOL_METRICS = ('diverged',)
METRIC_DEFAULTS = {'final_window': 2.0, 'recovery_attitude_bound_deg': 5.0,
                   'recovery_attitude': 'desired'}
RECOVERY_ATTITUDES = ('desired', 'reference')


def reference_attitude_error(table):
    """Geodesic angle (N,) [rad] between the body attitude and ``Rz(psi) Ry(theta)``."""
    q = np.stack([table['q' + c] for c in 'xyzw'], axis=1)
    x, y, z, w = q.T
    # R(q) entries needed for trace(R_ref^T R), R_ref = Rz(psi) Ry(theta)
    r00, r01, r02 = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)
    r10, r11, r12 = 2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
    r20, r22 = 2 * (x * z - y * w), 1 - 2 * (x * x + y * y)
    th, ps = table['theta_ref'], table['psi_ref']
    ct, st, cp, sp = np.cos(th), np.sin(th), np.cos(ps), np.sin(ps)
    # columns of R_ref: e1' = (cp ct, sp ct, -st), e2' = (-sp, cp, 0), e3' = (cp st, sp st, ct)
    tr = (cp * ct * r00 + sp * ct * r10 - st * r20) + (-sp * r01 + cp * r11) + \
        (cp * st * r02 + sp * st * r12 + ct * r22)
    return np.arccos(np.clip(0.5 * (tr - 1.0), -1.0, 1.0))


def recovery_time(t, err, bound):
    """First time after which ``err`` stays <= ``bound`` to the end (0, or inf if never)."""
    above = ~(np.asarray(err) <= bound)        # NaN counts as above
    if not above.any():
        return 0.0
    last = int(np.flatnonzero(above)[-1])
    return math.inf if last == len(t) - 1 else float(t[last + 1])


def metrics_from_run(summary, table, settings, torque_limit_y, dt):
    """The :data:`METRICS` of one run from ``scenario.run``'s summary and table."""
    t = table['t']
    e = table['pos_err']
    n_win = max(1, int(round(settings['final_window'] / dt)))
    diverged = bool(summary.get('diverged'))
    deg = math.degrees

    def wmax(x):
        return math.nan if diverged else float(np.max(x[-n_win:]))

    att = (table['att_err'] if settings['recovery_attitude'] == 'desired'
           else reference_attitude_error(table))
    bound = math.radians(settings['recovery_attitude_bound_deg'])
    tau_y = np.maximum(np.abs(table['tau1_y']), np.abs(table['tau2_y']))
    return {
        'diverged': diverged,
        'final_position_error': wmax(e),
        'final_x_axis_error_deg': deg(wmax(table['x_axis_err'])),
        'final_attitude_error_deg': deg(wmax(table['att_err'])),
        'rms_position_error': float(np.sqrt(np.nanmean(e ** 2))),
        'max_position_error': float(np.nanmax(e)),
        'max_x_axis_error_deg': deg(float(np.nanmax(table['x_axis_err']))),
        'max_attitude_error_deg': deg(float(np.nanmax(table['att_err']))),
        'recovery_time': math.inf if diverged else recovery_time(t, att, bound),
        'max_thrust': float(np.nanmax(np.maximum(table['T1'], table['T2']))),
        'joint_torque_saturation': float(np.mean(tau_y >= torque_limit_y * (1 - 1e-9))),
        'controller_errors': int(summary.get('controller_errors', 0)),
    }


def evaluate(metrics, criteria):
    """``{metric: passed}`` for each criterion; NaN never passes a bound."""
    out = {}
    for metric, bound in criteria.items():
        value = metrics.get(metric, math.nan)
        if metric in BOOL_METRICS:
            out[metric] = bool(value) == bound
            continue
        v = float(value)
        ok = not math.isnan(v)
        if 'max' in bound:
            ok = ok and v <= bound['max']
        if 'min' in bound:
            ok = ok and v >= bound['min']
        out[metric] = ok
    return out

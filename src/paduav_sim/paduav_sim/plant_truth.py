"""The plant's true vehicle: the controller's model with a scenario's ``plant:`` over it.

:class:`PlantModel` (mass, inertia, arm length, thrust and torque limits, rotor lag, hinge
stops and friction) defaults to the controller's model and is set separately by a scenario's
``plant:`` block (:func:`plant_tree`, :func:`plant_model`); :class:`paduav_sim.world.SimWorld`
flies it.
"""

from dataclasses import dataclass, field

import numpy as np

from paduav_control.core.params import VehicleParams
from paduav_control.core.schema import merge


@dataclass
class PlantModel:
    """The plant's true vehicle (a scenario's ``plant:``; the controller's model by default).

    ``vehicle`` (masses, inertias, arm length, thrust and torque limits, gravity),
    ``rotor_time_constant`` [s], ``clip_torque``, ``hinge`` (the ``hinge:`` section, radians).
    """

    vehicle: VehicleParams = field(default_factory=VehicleParams)
    rotor_time_constant: float = 0.0
    clip_torque: bool = True
    hinge: dict = None


def plant_tree(params, plant=None):
    """The plant's tree (:data:`~paduav_control.core.schema.PLANT_SCHEMA`, radians).

    The controller's model (:class:`PaduavParams` ``params``) with a scenario's validated
    partial ``plant:`` tree (``vehicle``, ``rotor_time_constant``, ``clip_torque``,
    ``hinge``) merged over it.
    """
    raw = params.raw
    base = {'vehicle': {f: (v.tolist() if isinstance(v, np.ndarray) else v)
                        for f, v in vars(params.vehicle).items()},
            'rotor_time_constant': raw['sim']['rotor_time_constant'],
            'clip_torque': raw['sim']['clip_torque'], 'hinge': raw['hinge']}
    return merge(base, plant or {})


def plant_model(params, plant=None):
    """:class:`PlantModel` of :func:`plant_tree`: the model with ``plant:`` merged over it."""
    tree = plant_tree(params, plant)
    vehicle = VehicleParams(**{k: (np.array(v, dtype=float) if isinstance(v, list) else v)
                               for k, v in tree['vehicle'].items()})
    return PlantModel(vehicle, float(tree['rotor_time_constant']), bool(tree['clip_torque']),
                      dict(tree['hinge']))

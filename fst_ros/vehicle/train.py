"""Trains of vertical cars, and the vehicle model every solver uses (one wheelset or many).

:class:`~fst_ros.vehicle.params.TrainParams` is the typed parameter set of a train of identical
cars (body bounce + pitch, two bogies in bounce + pitch, four wheelsets in bounce; primary
suspension per wheelset, secondary per bogie), loaded from ``config/train_reference.yaml``.
:class:`VehicleModel` is what the couplings, tables and the online solver take: the wheelsets'
offsets along the track, their static loads and the vehicle's dynamic stiffness matrix V(w) at
the contact points, from the general multibody assembly (:mod:`fst_ros.vehicle.multibody`). The
paper's half vehicle (:class:`~fst_ros.vehicle.params.VehicleParams`) is the one-wheelset
vehicle model.

Geometry and numbering. Both rails are one beam, so each load is a whole wheelset. Wheelsets
are numbered 1..n from the front of the train (the end that leads when it moves towards
increasing chainage); wheelset j is at chainage ``x_1 + offsets[j-1]`` with ``offsets[0] = 0``
and the others negative (behind). Car c (1-based) has its centre at ``-(c - 1) car_length -
(bogie_half_distance + axle_half_distance)`` from wheelset 1, its wheelsets at +-b +-a from its
centre. The cars are not coupled vertically (couplers carry no vertical load). Units: SI.
"""
from __future__ import annotations

import hashlib
import math

import numpy as np

from fst_ros.vehicle.multibody import Assembly, Body, Link
from fst_ros.vehicle.params import TrainParams, VehicleParams


def car_assembly_parts(p, car, centre):
    """Bodies, links and contact names of car ``car`` (1-based) centred at chainage ``centre``."""
    b, a = p.bogie_half_distance, p.axle_half_distance
    body = f'car{car}_body'
    bodies = [Body(body, p.body_mass, centre, p.body_pitch_inertia)]
    links, contacts = [], []
    for k, side in enumerate((+1.0, -1.0)):
        bogie = f'car{car}_bogie{k + 1}'
        xb = centre + side * b
        bodies.append(Body(bogie, p.bogie_mass, xb, p.bogie_pitch_inertia))
        links.append(Link(body, bogie, xb, p.secondary_stiffness, p.secondary_damping))
        for m, s2 in enumerate((+1.0, -1.0)):
            ws = f'car{car}_wheelset{2 * k + m + 1}'
            xw = xb + s2 * a
            bodies.append(Body(ws, p.wheelset_mass, xw))
            links.append(Link(bogie, ws, xw, p.primary_stiffness, p.primary_damping))
            contacts.append(ws)
    return bodies, links, contacts


class VehicleModel:
    """Wheelset offsets, static loads and V(w) of a vehicle: a train or the half vehicle.

    Build with :meth:`from_params` (TrainParams or VehicleParams).

    Attributes
    ----------
    params : TrainParams or VehicleParams
    assembly : Assembly
    offsets : ndarray (n,)
        Wheelset chainages relative to wheelset 1, m (0 first, the others behind: negative).
    names : tuple of str
        'wheelset_1' .. 'wheelset_n'.
    static_loads : ndarray (n,)
        Static wheelset loads, N (the mean contact forces of a statically determinate vehicle).
    kH : float or None
        Linearised Hertzian contact stiffness per wheelset (N/m), None for rigid contact.
    car_centre_offset : float
        Chainage of the first car's centre relative to wheelset 1, m (0 for the half vehicle).
    """

    def __init__(self, params, assembly, offsets, kH, car_centre_offset=0.0):
        self.params = params
        self.assembly = assembly
        self.offsets = np.asarray(offsets, dtype=float)
        self.names = tuple(f'wheelset_{j + 1}' for j in range(self.offsets.size))
        self.kH = kH
        self.static_loads = assembly.static_contact_loads()
        self.car_centre_offset = float(car_centre_offset)

    @classmethod
    def from_params(cls, params):
        """The vehicle model of a TrainParams (train) or VehicleParams (half vehicle)."""
        if isinstance(params, VehicleModel):
            return params
        if isinstance(params, VehicleParams):
            asm = Assembly([Body('sprung', params.M1), Body('wheelset_1', params.M2)],
                           [Link('sprung', 'wheelset_1', 0.0, params.ku, params.cu)],
                           ['wheelset_1'], params.g)
            return cls(params, asm, [0.0], params.kH)
        if isinstance(params, TrainParams):
            lead = params.bogie_half_distance + params.axle_half_distance
            bodies, links, contacts = [], [], []
            for car in range(1, params.n_cars + 1):
                centre = -(car - 1) * params.car_length - lead
                bb, ll, cc = car_assembly_parts(params, car, centre)
                bodies += bb
                links += ll
                contacts += cc
            asm = Assembly(bodies, links, contacts, params.g)
            x = np.array([asm._body[c].x for c in contacts])
            return cls(params, asm, np.round(x - x[0], 12), params.kH,
                       car_centre_offset=round(-lead - x[0], 12))
        raise TypeError(f'expected TrainParams or VehicleParams, got {type(params).__name__}')

    # -- identity -------------------------------------------------------------------------
    @property
    def n_wheelsets(self):
        """Number of wheelsets (contact points)."""
        return self.offsets.size

    @property
    def kind(self):
        """'train' or 'half_vehicle'."""
        return 'train' if isinstance(self.params, TrainParams) else 'half_vehicle'

    def digest(self):
        """SHA-256 (hex) of the kind and the parameters."""
        return hashlib.sha256(f'{self.kind}:{self.params.digest()}'.encode()).hexdigest()

    def describe(self):
        """One line: kind, wheelsets, offsets and static loads."""
        offs = ', '.join(f'{d:g}' for d in self.offsets)
        return (f'{self.kind}: {self.n_wheelsets} wheelset(s) at [{offs}] m from wheelset 1, '
                f'static loads {self.static_loads.min():.0f}-{self.static_loads.max():.0f} N')

    # -- dynamics -------------------------------------------------------------------------
    def contact_stiffness(self, omega):
        """V(w) (N/m), shape (len(omega), n, n): contact force harmonics per wheelset
        displacement harmonics (compressive / downward positive), the weight excluded."""
        return self.assembly.contact_stiffness(omega)

    def contact_receptance(self, omega):
        """The vehicle's dynamic receptance matrix (m/N) at the wheelsets, (len(omega), n, n),
        w != 0: wheelset displacement per force applied to the wheelsets (both downward);
        ``-inv(contact_stiffness(w))``."""
        return self.assembly.contact_receptance(omega)

    def fixed_wheelset_frequencies(self):
        """Undamped natural frequencies (Hz) of the vehicle on held wheelsets (body, bogies)."""
        return self.assembly.fixed_contact_frequencies()

    # -- direction ------------------------------------------------------------------------
    def reversed_order(self):
        """Wheelset permutation for travel towards decreasing chainage.

        Returns ``perm`` such that wheelset ``perm[m]`` (0-based) of this vehicle takes the
        place of wheelset m of the same vehicle moving towards increasing chainage: for travel
        in -x the mirrored problem is this vehicle moving in +x with its wheelsets in the
        reverse order. Raises ValueError when the vehicle is not mirror symmetric (every train
        of identical symmetric cars is).
        """
        perm = np.arange(self.n_wheelsets)[::-1]
        mirrored = -(self.offsets[perm] - self.offsets[perm[0]])
        if not np.allclose(mirrored, self.offsets, atol=1e-9):
            raise ValueError('the vehicle is not mirror symmetric: travel in -x is undefined')
        w = 2.0 * math.pi * np.array([0.7, 3.1, 17.0])
        V = self.contact_stiffness(w)
        if not np.allclose(V[:, perm][:, :, perm], V, rtol=1e-9, atol=0.0):
            raise ValueError('the vehicle dynamics are not mirror symmetric')
        return perm

    @property
    def length(self):
        """Distance from the first to the last wheelset, m."""
        return float(self.offsets[0] - self.offsets[-1])


def load_vehicle_model(train_file=None, vehicle_file=None):
    """The VehicleModel of a train YAML (``train:``), else of a vehicle YAML, else the
    reference half vehicle."""
    if train_file:
        return VehicleModel.from_params(TrainParams.from_yaml(train_file))
    if vehicle_file:
        return VehicleModel.from_params(VehicleParams.from_yaml(vehicle_file))
    return VehicleModel.from_params(VehicleParams.reference())

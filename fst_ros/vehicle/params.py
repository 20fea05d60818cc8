"""Vehicle parameters: the half vehicle (sprung mass on a suspension over an unsprung mass) and
trains of vertical cars (:class:`TrainParams`, geometry in :mod:`fst_ros.vehicle.train`)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from fst_ros.paramset import ParameterError, ParamSet, param


@dataclass(frozen=True)
class VehicleParams(ParamSet):
    """Half vehicle of Hussein & Hunt (2004), SI units.

    Sprung mass ``M1`` rides on a suspension of stiffness ``ku`` and viscous damping given by
    the damping ratio ``zeta`` (``cu = 2 zeta sqrt(ku M1)``) over the unsprung mass ``M2``,
    which is in contact with the rail: rigidly (``kH`` unset) or through a linearised Hertzian
    contact spring of stiffness ``kH`` in series.
    """

    M1: float = param('kg', 'sprung mass', lower=0.0)
    M2: float = param('kg', 'unsprung mass', lower=0.0)
    ku: float = param('N/m', 'suspension stiffness', lower=0.0)
    zeta: float = param('-', 'suspension damping ratio cu / (2 sqrt(ku M1))', lower=0.0,
                        lower_open=False, upper=10.0)
    kH: float = param('N/m', 'linearised Hertzian contact stiffness (unset: rigid contact)',
                      lower=0.0, optional=True)
    g: float = param('m/s^2', 'gravitational acceleration', lower=0.0)

    yaml_key = 'vehicle'
    reference_file = 'vehicle_reference.yaml'

    @property
    def cu(self):
        """Suspension viscous damping in N*s/m."""
        return 2.0 * self.zeta * math.sqrt(self.ku * self.M1)

    @property
    def weight(self):
        """Static wheel load (M1 + M2) g in N (downward)."""
        return (self.M1 + self.M2) * self.g

    def sprung_frequency(self):
        """Natural frequency of the sprung mass on the suspension (unsprung mass fixed), Hz."""
        return math.sqrt(self.ku / self.M1) / (2.0 * math.pi)


@dataclass(frozen=True)
class TrainParams(ParamSet):
    """A train of ``n_cars`` identical vertical cars (SI units; see the module docstring)."""

    body_mass: float = param('kg', 'car body mass', lower=0.0)
    body_pitch_inertia: float = param('kg*m^2', 'car body pitch inertia about its centre',
                                      lower=0.0)
    bogie_mass: float = param('kg', 'mass of one bogie frame', lower=0.0)
    bogie_pitch_inertia: float = param('kg*m^2', 'pitch inertia of one bogie frame', lower=0.0)
    wheelset_mass: float = param('kg', 'unsprung mass of one wheelset', lower=0.0)
    primary_stiffness: float = param('N/m', 'primary suspension stiffness per wheelset',
                                     lower=0.0)
    primary_damping: float = param('N*s/m', 'primary suspension damping per wheelset',
                                   lower=0.0, lower_open=False)
    secondary_stiffness: float = param('N/m', 'secondary suspension stiffness per bogie',
                                       lower=0.0)
    secondary_damping: float = param('N*s/m', 'secondary suspension damping per bogie',
                                     lower=0.0, lower_open=False)
    bogie_half_distance: float = param('m', 'bogie centre distance from the car centre',
                                       lower=0.0)
    axle_half_distance: float = param('m', 'axle distance from its bogie centre', lower=0.0)
    kH: float = param('N/m', 'linearised Hertzian contact stiffness per wheelset (unset: '
                      'rigid contact)', lower=0.0, optional=True)
    g: float = param('m/s^2', 'gravitational acceleration', lower=0.0)
    n_cars: float = param('-', 'number of cars in the train (an integer >= 1)', lower=1.0,
                          lower_open=False, upper=64.0)
    car_length: float = param('m', 'distance between adjacent car centres (length over '
                              'couplers)', lower=0.0)

    yaml_key = 'train'
    reference_file = 'train_reference.yaml'

    def __post_init__(self):
        super().__post_init__()
        if self.n_cars != int(self.n_cars):
            raise ParameterError(f'TrainParams.n_cars must be an integer >= 1, got '
                                 f'{self.n_cars}')
        object.__setattr__(self, 'n_cars', int(self.n_cars))
        b, a = self.bogie_half_distance, self.axle_half_distance
        if not a < b:
            raise ParameterError(f'TrainParams: the axles (+-{a} m from their bogie centre) '
                                 f'must lie within the bogie distance ({b} m)')
        if self.n_cars > 1 and not self.car_length > 2.0 * (a + b):
            raise ParameterError(f'TrainParams.car_length must exceed the car\'s wheelbase '
                                 f'2 (b + a) = {2 * (a + b)} m, got {self.car_length} m')

    @property
    def wheelset_load(self):
        """Static load of one wheelset, (body/4 + bogie/2 + wheelset) g in N."""
        return (self.body_mass / 4.0 + self.bogie_mass / 2.0 + self.wheelset_mass) * self.g

    def equivalent_half_vehicle(self):
        """The isolated-wheelset estimate: a half vehicle with the wheelset as unsprung mass,
        the rest of its static load as sprung mass on the primary suspension (M1 =
        load / g - wheelset mass, ku = primary stiffness, cu = primary damping)."""
        M1 = self.wheelset_load / self.g - self.wheelset_mass
        zeta = self.primary_damping / (2.0 * math.sqrt(self.primary_stiffness * M1))
        return VehicleParams(M1=M1, M2=self.wheelset_mass, ku=self.primary_stiffness,
                             zeta=zeta, kH=self.kH, g=self.g)



def load_track_vehicle(track_file=None, vehicle_file=None):
    """(TrackParams, VehicleParams) from YAML files, each defaulting to the reference set."""
    from fst_ros.track.params import TrackParams
    track = TrackParams.from_yaml(track_file) if track_file else TrackParams.reference()
    vehicle = (VehicleParams.from_yaml(vehicle_file) if vehicle_file
               else VehicleParams.reference())
    return track, vehicle

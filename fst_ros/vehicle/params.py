"""Parameters of the half vehicle: sprung mass on a suspension over an unsprung mass."""
from __future__ import annotations

import math
from dataclasses import dataclass

from fst_ros.paramset import ParamSet, param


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


def load_track_vehicle(track_file=None, vehicle_file=None):
    """(TrackParams, VehicleParams) from YAML files, each defaulting to the reference set."""
    from fst_ros.track.params import TrackParams
    track = TrackParams.from_yaml(track_file) if track_file else TrackParams.reference()
    vehicle = (VehicleParams.from_yaml(vehicle_file) if vehicle_file
               else VehicleParams.reference())
    return track, vehicle

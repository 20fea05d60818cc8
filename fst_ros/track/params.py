"""Parameters of the floating-slab track (both rails as one beam, slab beam, pads, bearings)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from fst_ros.paramset import ParamSet, param


@dataclass(frozen=True)
class TrackParams(ParamSet):
    """Floating-slab track of slabs of length ``L`` on a rigid tunnel invert, SI units.

    The upper Euler-Bernoulli beam stands for both rails (bending stiffness ``EI1``, mass ``m1``),
    the lower one for the slab (``EI2``, ``m2``). Rail pads are a continuous layer of springs and
    dashpots (``k1``, ``c1`` per metre of track), slab bearings another (``k2``, ``c2``). With
    ``slab_joints='free'`` each slab has free ends (zero moment and shear) and the rail is
    continuous; ``'continuous'`` joins the slabs into one beam (no joints: the uniform limit).
    ``EI2 = 0`` makes the slab a pure mass layer.
    """

    EI1: float = param('N*m^2', 'rail bending stiffness (both rails)', lower=0.0)
    m1: float = param('kg/m', 'rail mass per unit length (both rails)', lower=0.0)
    k1: float = param('N/m^2', 'rail pad stiffness per unit length of track', lower=0.0)
    c1: float = param('N*s/m^2', 'rail pad viscous damping per unit length (> 0: the'
                      'Periodic-Fourier integral needs damping)', lower=0.0)
    EI2: float = param('N*m^2', 'slab bending stiffness (0: slab as a pure mass layer)',
                       lower=0.0, lower_open=False)
    m2: float = param('kg/m', 'slab mass per unit length', lower=0.0)
    k2: float = param('N/m^2', 'slab bearing stiffness per unit length of track', lower=0.0)
    c2: float = param('N*s/m^2', 'slab bearing viscous damping per unit length (> 0)',
                      lower=0.0)
    L: float = param('m', 'slab length = period of the track', lower=0.0)
    slab_joints: str = param('', "'free': discrete slabs with free ends; 'continuous': no joints",
                             choices=('free', 'continuous'))

    yaml_key = 'track'
    reference_file = 'track_reference.yaml'

    @property
    def continuous(self):
        """True when the slab is continuous across units (no joints)."""
        return self.slab_joints == 'continuous'

    def slab_passing_frequency(self, speed):
        """Slab-passing frequency v/L in Hz for a speed in m/s (absolute value)."""
        return abs(speed) / self.L

    def uncoupled_frequencies(self):
        """Natural frequencies in Hz: rail on pads over a fixed slab, slab on bearings, whole
        track (rail + slab mass) on bearings, and slab between pads and bearings (rail fixed)."""
        two_pi = 2.0 * math.pi
        return {
            'rail_on_pads': math.sqrt(self.k1 / self.m1) / two_pi,
            'slab_on_bearings': math.sqrt(self.k2 / self.m2) / two_pi,
            'track_on_bearings': math.sqrt(self.k2 / (self.m1 + self.m2)) / two_pi,
            'slab_between_layers': math.sqrt((self.k1 + self.k2) / self.m2) / two_pi,
        }

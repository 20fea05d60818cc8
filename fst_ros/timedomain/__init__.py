"""Independent finite-element time-domain simulator of the half vehicle on floating-slab track.

It shares no code with the frequency-domain solvers of :mod:`fst_ros.track` and
:mod:`fst_ros.vehicle` (only their parameter dataclasses) and serves as their proof. Rail and
slab are cubic Hermite Euler-Bernoulli beam elements on a common mesh (free slab joints by
duplicated slab nodes), pads and bearings consistent Winkler layers; the moving half vehicle is
coupled through the Hermite shape functions of the rail element under the wheel and integrated
with the HHT-alpha method on a constant, once-factorised track matrix.

Conventions: displacements positive downward, contact force positive compressive [N], position
x [m] with slab joints at x = j L, slab phase s = x mod L in [0, L).

Main entry points: :func:`simulate` (a run), :func:`steady_state_cycle` and :func:`dmf`
(post-processing), :func:`simulate_train` and :func:`train_steady_cycle` (several wheelsets: a
train of vertical cars, :mod:`.car` and :mod:`.train`), :mod:`fst_ros.cli.timedomain` (command
line), :mod:`.exact` (reference solutions of the uniform track) and :mod:`.convergence`
(refinement studies). Rail roughness (:mod:`.roughness`: :class:`HarmonicRoughness`, a sum of
cosines, and :func:`lead_in`, its fade-in from the start) enters the contact condition of
both simulators through their ``roughness=`` argument. Both report the bearing force of every
slab on the invert (``slab_force``, ``slab_index`` of their results; :mod:`.slab_force`).
"""
from fst_ros.timedomain.analysis import SteadyCycle, dmf, mean_force, steady_state_cycle
from fst_ros.timedomain.profile import SpeedProfile, kmh
from fst_ros.timedomain.roughness import HarmonicRoughness, LeadIn, lead_in
from fst_ros.timedomain.simulate import (FEResult, FESettings, default_duration, settle_time,
                                         simulate, static_state)
from fst_ros.timedomain.train import (FETrainResult, TrainSteadyCycle, simulate_train,
                                      train_mean_force, train_steady_cycle)

__all__ = ['FEResult', 'FESettings', 'FETrainResult', 'HarmonicRoughness', 'LeadIn',
           'SpeedProfile', 'SteadyCycle', 'TrainSteadyCycle', 'default_duration', 'dmf', 'kmh',
           'lead_in', 'mean_force', 'settle_time',
           'simulate', 'simulate_train', 'static_state', 'steady_state_cycle',
           'train_mean_force', 'train_steady_cycle']

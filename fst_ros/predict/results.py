"""What one prediction of the engine is (:mod:`fst_ros.predict.engine`): :class:`Output`,
with every wheelset of a train (:class:`Wheelsets`) and the loaded slabs on the invert
(:class:`~fst_ros.predict.invert.InvertLoad`). Units and signs of the core: N, m, downward +.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fst_ros.predict.invert import InvertLoad


@dataclass
class Wheelsets:
    """Every wheelset of one train prediction, numbered as the vehicle (index j = wheelset j+1)."""

    names: tuple                 #: 'wheelset_1', ...
    chainages: np.ndarray        #: chainage of each wheelset, m
    forces: np.ndarray           #: contact force, N, compressive + (static load off slab)
    rail_displacements: np.ndarray   #: m, downward + (NaN off slab)
    min_forces: np.ndarray       #: minimum force over the slab period, N (NaN off slab)
    static_loads: np.ndarray     #: N
    sections: tuple              #: section name of each wheelset, '' outside floating slab
    reference_section: str = ''  #: the section whose joint set the slab phase ('' = none)
    #: the roughness part included in ``forces`` (N), zeros where none
    roughness_forces: np.ndarray | None = None


@dataclass
class Output:
    """One prediction, in the units and sign conventions of the core (N, m, downward +)."""

    stamp: int                   #: header stamp of the position sample (ns)
    chainage: float              #: m
    speed: float                 #: signed speed used, m/s
    force: float                 #: contact force, N, compressive positive
    rail_displacement: float     #: m, downward positive (NaN outside floating slab)
    phase: float                 #: slab phase, m (NaN outside floating slab)
    flags: int                   #: online solver Flags
    section: str                 #: floating-slab section name, '' outside
    quasi_steady_error: float = 0.0   #: estimated error of the steady-state assumption, x W
    #: a train: every wheelset (the fields above are wheelset 1's); None for the half vehicle
    wheelsets: Wheelsets | None = None
    roughness_force: float = 0.0      #: the roughness part included in ``force``, N
    roughness_section: str = ''       #: section(s) of the roughness part, '' = none included
    #: the loaded slabs' force on the invert; None = none (no slab loaded, or disabled)
    invert: InvertLoad | None = None

"""The force the track puts on the tunnel invert: the vibration source, and insertion loss.

With the paper's rigid tunnel the slab bearings' force on the invert is the vibration source:

    q(x, t) = k2 y2 + c2 dy2/dt        (N/m, downward on the invert positive),

and slab j (on ``[j L, (j + 1) L)`` from a joint) puts the total force ``F_j(t) = integral of
q over the slab`` (N) on it. Modules:

* :mod:`.bearing` -- per unit moving harmonic load (Periodic-Fourier method): the force of one
  slab against the load's position (:func:`~.bearing.slab_force_receptance`), the distributed
  force (:func:`~.bearing.bearing_force_density`) and the total force on the whole invert,
  exact lines without quadrature (:func:`~.bearing.total_invert_transfer`);
* :mod:`.history` -- a half vehicle or a train, smooth rail (the slab-joint excitation) and
  with roughness: every slab's force history (:func:`~.history.slab_force_history`) and the
  distributed force at fixed points (:func:`~.history.bearing_force_field`);
* :mod:`.passage` -- one slab's force during a passage as an exact spectrum (what a point of
  the tunnel beside the track sees) and its smooth history by the inverse transform;
* :mod:`.online` -- the online force on the invert: one slab's passage curve per speed of the
  node's harmonic table (:class:`~.online.InvertTable`), interpolated per update; the curve
  itself by one combined integral per speed in :mod:`.curve`;
* :mod:`.uniform` -- closed forms on uniform track: the continuous slab and direct fixation
  (the same rail on the same pads on the rigid invert);
* :mod:`.spectrum` -- third-octave spectra of the force on the invert under random roughness
  and the insertion loss of a floating slab against direct fixation.

Conventions as everywhere in fst_ros: SI units; displacements, loads and roughness positive
downward; contact force compressive positive; time factor exp(+i w t); slab phase from a joint.
"""

"""Cross-receptances of several moving wheelsets (fst_ros.track.cross)."""
import math
import tracemalloc

import numpy as np
import pytest

from fst_ros.track import periodic_fourier as pf
from fst_ros.track.cross import (assemble, band_to_dense, cross_receptance, offset_differences,
                                 offset_receptances)
from fst_ros.track.params import TrackParams

CAR = [0.0, -2.4, -12.6, -15.0]
TIGHT = pf.QuadratureSettings(rtol=1e-9, max_nodes=2_000_000)


def test_offset_differences_index_every_pair():
    d, idx = offset_differences(CAR)
    a = np.array(CAR)
    assert d.size == 9 and np.allclose(d[idx], a[:, None] - a[None, :], atol=1e-12)
    assert np.allclose(d, -d[::-1])


def test_one_wheelset_is_the_single_wheel_receptance(track):
    """The same nodes and the same sums: equal to round-off (measured 2.2e-16)."""
    v = 80 / 3.6
    one = cross_receptance(track, v, 8, [0.0])
    ref = pf.harmonic_receptance(track, v, 8)
    assert one.value.shape == (1, 1, 17, 17)
    assert np.abs(one.value[0, 0] - ref.value[0]).max() <= 1e-14 * np.abs(ref.value).max()
    assert one.n_nodes == ref.n_nodes


@pytest.mark.parametrize('d', [2.4, -2.4, -10.2])
def test_offsets_agree_with_separate_tight_solves(track, d):
    """One pass for all offsets (Filon-type panel sums of the shared integrand) against
    harmonic_receptance at the offset with rtol 1e-9: measured 5.4e-10 (-2.4 m), 5.1e-10
    (2.4 m), 2.7e-10 (-10.2 m) of max |H|, at the default rtol 1e-6."""
    v = 80 / 3.6
    S = 11
    c = cross_receptance(track, v, S, CAR)
    i = int(np.argmin(np.abs(c.differences - d)))
    ref = pf.harmonic_receptance(track, v, S, outputs=[('rail', d)], settings=TIGHT).value[0]
    scale = np.abs(c.H_d).max()
    assert np.abs(c.H_d[i] - ref).max() <= 1.6e-9 * scale
    assert c.converged and c.rel_error <= 1e-6


def test_static_cross_receptances_are_reciprocal(track):
    """At v = 0 the rail under wheelset j per load at k equals that under k per load at j
    (Maxwell-Betti), in every harmonic; the pass never uses it (measured 2.1e-9 of max |H|,
    both checks)."""
    c = cross_receptance(track, 0.0, 6, CAR)
    H = c.value
    assert np.abs(H - H.transpose(1, 0, 2, 3)).max() <= 6e-9 * np.abs(H).max()
    # and a static field is Toeplitz in the harmonics: H[p, n] depends on p - n only
    assert np.abs(H[0, 1, 1:, 1:] - H[0, 1, :-1, :-1]).max() <= 6e-9 * np.abs(H).max()


def test_assemble_puts_each_wheel_on_its_own_slab_phase():
    """A whole-slab offset adds no phase: wheelsets L apart see the same H^(d) blocks."""
    rng = np.random.default_rng(1)
    Hd = rng.normal(size=(3, 5, 5)) + 1j * rng.normal(size=(3, 5, 5))
    d, idx = offset_differences([0.0, -6.0])
    out = assemble(Hd, idx, [0.0, -6.0], 6.0)
    assert np.allclose(out[1, 0], Hd[idx[1, 0]]) and np.allclose(out[0, 1], Hd[idx[0, 1]])
    half = assemble(Hd, idx, [0.0, -3.0], 6.0)
    p = np.arange(-2, 3)
    sign = (-1.0) ** p
    assert np.allclose(half[1, 1], sign[:, None] * Hd[idx[1, 1]] * sign[None, :])


def test_banded_pass_is_the_dense_pass_inside_the_band():
    """offset_receptances(band=B): the entries |p - n| <= B equal the dense pass's within the
    quadrature error (measured 1.6e-13 of max |H|, stated 4e-7: the band's rows beyond
    |p| <= S join the error norm, 1995 nodes against 1965; to round-off on the same nodes),
    the dropped ones are small (1e-5 of max |H| beyond 8 on the reference track), and
    band_to_dense puts them back in place."""
    track = TrackParams.reference()
    v = 60 / 3.6
    omega0 = 0.37 * 2 * math.pi * v / track.L
    S, B = 10, 8
    d = [0.0, -2.4, 12.6]
    full = offset_receptances(track, v, S, d, omega0=omega0)
    band = offset_receptances(track, v, S, d, omega0=omega0, band=B)
    assert band.value.shape == (3, 2 * B + 1, 2 * S + 1)
    assert full.n_nodes <= band.n_nodes <= 1.05 * full.n_nodes
    dense = band_to_dense(band.value, S)
    p = np.arange(2 * S + 1)
    inside = np.abs(p[:, None] - p[None, :]) <= B
    ref = np.abs(full.value).max()
    assert np.abs((dense - full.value)[:, inside]).max() < 5e-13 * ref
    assert np.all(dense[:, ~inside] == 0.0)
    assert 1e-7 * ref < np.abs(full.value[:, ~inside]).max() < 3e-5 * ref


def test_filon_sums_take_many_offsets_in_blocks_of_bounded_memory(monkeypatch):
    """100 offsets up to 150 m on 64 panels: the phase factors of all offsets at once are
    64 x 100 x 64-256 fine points (traced peak 11.6 MiB); in blocks of FILON_BYTES (here
    0.5 MiB) the peak stays within twice it (measured 0.72 MiB), with the same sums (bit for
    bit here) as one block, and the sums are the integrals of a Gaussian against
    exp(-i xi d) (closed form)."""
    from fst_ros.track import cross
    from fst_ros.track.quadrature import NODES, W_GAUSS, W_KRONROD, dxi_dt, xi_of_t
    X = 4.0
    edges = np.linspace(-0.8, 0.8, 65)                  # t: 64 panels over |xi| < ~6 rad/m
    half = 0.5 * np.diff(edges)
    t = 0.5 * (edges[:-1] + edges[1:])[:, None] + half[:, None] * NODES[None, :]
    xi, jac = xi_of_t(t, X), dxi_dt(t, X) * half[:, None]
    wk = W_KRONROD[None, :] * jac
    Y = np.exp(-xi ** 2)[:, :, None] * np.array([1.0, 2.0 - 1.0j])
    d = np.linspace(-150.0, 150.0, 100)
    rows = np.arange(d.size)

    def sums():
        kron = np.zeros((64, d.size, 2), dtype=complex)
        gauss = np.zeros_like(kron)
        tracemalloc.start()
        try:
            cross.filon_sums(xi, wk, Y, d, 150.0, X, kron, gauss, rows)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        return kron, peak

    whole, peak_whole = sums()
    monkeypatch.setattr(cross, 'FILON_BYTES', 2 ** 19)
    blocks, peak = sums()
    assert peak < 2 * 2 ** 19 < peak_whole
    assert np.abs(blocks - whole).max() < 1e-15 * np.abs(whole).max()
    exact = math.sqrt(math.pi) * np.exp(-d ** 2 / 4.0)     # the Gaussian's far tails are < 1e-15
    total = blocks.sum(axis=0)
    assert np.abs(total[:, 0] - exact).max() < 1e-12
    assert np.abs(total[:, 1] - (2.0 - 1.0j) * total[:, 0]).max() < 1e-14

"""The shared link helper of the compiled channel steps (``channel_kernel._link_fate``).

The paper-link and the airtime kernels both decide a packet's fate with it; the whole-episode
equivalence tests (``test_channel.py``, ``test_fused_step.py``, ``test_burst_loss.py``) check
the kernels against the NumPy steps. Here each branch is checked against its scalar formula
(``math``: the same libm as Numba) bit for bit, with uniform draws placed exactly at the success
probability and one ulp below it, so a change in the order of the SNR sum shows.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("numba")

from auv_envs.core import channel_kernel as ck  # noqa: E402

SL, NL, ALPHA, THR, WIDTH = 168.0, 50.0 + 10.0 * math.log10(5000.0), 6.0, 10.0, 2.0
C_SOUND = 1500.0


def _prm(delay_on=1.0, p_loss=0.0, dark=(np.inf, np.inf)):
    prm = np.zeros(18)
    prm[4], prm[5], prm[6] = C_SOUND, delay_on, p_loss
    prm[7], prm[8], prm[9], prm[10] = SL - NL, ALPHA, THR, WIDTH
    prm[11:16] = (0.2, 0.4, 0.05, 0.7, 1.0 / 3.0)  # Gilbert-Elliott
    prm[16], prm[17] = dark
    return prm


def _fate(pos, draw, code, prm, order=ck.SNR_AIRTIME, tail=0.0, t0=2.0, ge=None):
    draws = np.full((1, 2, 2, 2), draw)
    ge = np.zeros((1, 2, 2), np.int8) if ge is None else ge
    dark_on = prm[17] > prm[16]
    sl, nl = (SL - NL, 0.0) if order == ck.SNR_PAPER else (SL, NL)
    return ck._link_fate(0, 0, 1, pos, t0, code, prm, draws, ge, order, sl, nl, tail, dark_on,
                         prm[16], prm[17])  # fmt: skip


def _p_ok(r, order):
    tl = 20.0 * math.log10(max(r, 1.0)) + ALPHA * r / 1000.0
    z = ((SL - NL) - tl - THR if order == ck.SNR_PAPER else SL - tl - NL - THR) / WIDTH
    return 0.5 * (1.0 + math.tanh(0.5 * z))


def _pos(dx, dy=0.0, dz=0.0):
    pos = np.zeros((1, 2, 3))
    pos[0, 0] = (10.0 + dx, -3.0 + dy, 4.0 + dz)
    pos[0, 1] = (10.0, -3.0, 4.0)
    return pos


@pytest.mark.parametrize("order", [ck.SNR_PAPER, ck.SNR_AIRTIME])
def test_snr_order_bit_for_bit(order):
    rng = np.random.default_rng(0)
    differ = 0
    for r in rng.uniform(0.5, 6000.0, 400):
        p = _p_ok(r, order)
        differ += p != _p_ok(r, 1 - order)
        pos = _pos(r)
        assert _fate(pos, p, 2, _prm(), order)[1] == ck.FATE_LOST  # draw < p is false
        assert _fate(pos, np.nextafter(p, -1.0), 2, _prm(), order)[1] == ck.FATE_OK
    assert differ > 0  # the two orders round differently on some ranges: the order matters


def test_range_arrival_bernoulli_and_blackout():
    pos = _pos(300.0, 400.0, 0.0)  # 500 m
    arrival, fate = _fate(pos, 0.5, 0, _prm())
    assert arrival == 2.0 + 500.0 / C_SOUND and fate == ck.FATE_OK
    assert _fate(pos, 0.5, 0, _prm(delay_on=0.0))[0] == 2.0  # no propagation delay
    assert _fate(pos, 0.69, 1, _prm(p_loss=0.3))[1] == ck.FATE_OK
    assert _fate(pos, 0.7, 1, _prm(p_loss=0.3))[1] == ck.FATE_LOST
    # the blackout judges arrival + tail (the airtime mode's reception end), in [start, end)
    end = 2.0 + 500.0 / C_SOUND + 0.5
    assert _fate(pos, 0.0, 0, _prm(dark=(end, 9.0)), tail=0.5)[1] == ck.FATE_DARK
    assert _fate(pos, 0.0, 0, _prm(dark=(end, 9.0)), tail=0.0)[1] == ck.FATE_OK
    assert _fate(pos, 0.0, 0, _prm(dark=(0.0, end)), tail=0.5)[1] == ck.FATE_OK


def test_gilbert_elliott_chain_advances_even_in_a_blackout():
    pos = _pos(100.0)
    ge = np.full((1, 2, 2), -1, np.int8)  # undrawn: starts from the stationary law
    prm = _prm(dark=(0.0, 100.0))
    assert _fate(pos, 0.1, 3, prm, ge=ge)[1] == ck.FATE_DARK
    assert ge[0, 0, 1] == 1  # 0.1 < stationary bad 1/3: the chain went bad all the same
    assert _fate(pos, 0.5, 3, _prm(), ge=ge)[1] == ck.FATE_LOST  # bad stays (0.5 >= 0.4)...
    assert ge[0, 0, 1] == 1  # ...and loses (0.5 < 1.0)
    assert _fate(pos, 0.3, 3, _prm(), ge=ge)[1] == ck.FATE_OK  # 0.3 < 0.4: good, 0.3 >= 0.05
    assert ge[0, 0, 1] == 0

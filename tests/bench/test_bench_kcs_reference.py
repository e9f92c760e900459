"""The reference row of `monocap bench kcs` (true depth, observed x/y) on the embedded demo walk."""
from __future__ import annotations

from monocap.bench.common import Sequence3D
from monocap.bench.kcs import REFERENCE, _task
from monocap.data import demo_walk


def test_reference_row_is_the_cost_of_the_2d_noise_alone():
    P, _ = demo_walk()
    seq = Sequence3D("35_01", "walk35", P)
    clean = _task((seq, 0, "clean", []))[REFERENCE][0]
    missing = _task((seq, 0, "10% missing", []))[REFERENCE][0]
    noisy = _task((seq, 0, "noise 5%", []))[REFERENCE][0]
    assert clean < 1e-6 and missing < 1e-6          # exact depth and exact image positions: no error
    # sigma = 5 % of the largest 2D range of motion, about 5-10 mm per coordinate for a 1.7 m walker
    assert 5.0 < noisy < 60.0

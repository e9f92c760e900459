"""monocap bench unseen: leave-one-subject-out on the CMU walks (needs ../shared/data/cmu/bvh)."""
import re

import numpy as np
import pytest

from monocap.io.paths import shared_data_dir

DATA = shared_data_dir()
pytestmark = pytest.mark.skipif(DATA is None or not (DATA / "cmu" / "bvh").exists(),
                                reason="needs ../shared/data/cmu/bvh")


def test_the_basis_never_holds_the_test_subject_or_subject_35():
    from monocap.bench.unseen import loso_basis, subject_walks
    walks = subject_walks()
    assert len(walks) >= 20 and "35" in walks
    b, wide = loso_basis(walks, "08")
    for basis in (b, wide):
        assert not any(s.startswith(("08_", "35_")) for s in basis.sources)
        assert len(basis.sources) == sum(len(d) for t, d in walks.items() if t not in ("08", "35"))
    # the walk-wide form: k = 30 with the prior, every subject weighing the same, mirrored (its mean symmetric)
    from monocap.methods.pca.basis import WIDE_K, WIDE_PRIOR, mirror_poses
    assert (wide.k, wide.prior, b.prior) == (WIDE_K, WIDE_PRIOR, 0.0)
    np.testing.assert_allclose(mirror_poses(wide.mean, wide.skeleton), wide.mean, atol=1e-12)
    # PCA components are nested: the first 6 of the k = 10 basis span the k = 6 basis
    from monocap.methods.pca.basis import fit_basis
    from monocap.skeleton import get_skeleton
    b6 = fit_basis([P for t, d in walks.items() if t not in ("08", "35") for P in d.values()],
                   get_skeleton("h36m17"), 6)
    np.testing.assert_allclose(np.abs((b.components[:6].reshape(6, -1) * b6.components.reshape(6, -1)).sum(1)),
                               1.0, atol=1e-6)


def test_bench_unseen_prints_every_row_with_finite_numbers(capsys):
    from monocap.bench.unseen import run
    assert run(["--subjects", "26,35", "--walks", "1", "--rows", "k=6 (thesis,mean pose", "--workers", "1"]) == 0
    out = capsys.readouterr().out
    rows = [ln for ln in out.splitlines() if ln.startswith("| 4.1 non-periodic k=6") or ln.startswith("| baseline")]
    assert len(rows) >= 2
    for ln in rows:
        cells = [c.strip() for c in ln.strip("|").split("|")]
        assert all(np.isfinite(float(re.match(r"[\d.]+", c).group())) for c in cells[2:5]), ln
    # the basis beats the constant pose on these walkers
    mean = {ln.split("|")[1].strip(): float(ln.split("|")[3]) for ln in rows if "| clean" in ln}
    assert mean["4.1 non-periodic k=6 (thesis, shipped)"] < mean["baseline: mean pose aligned"]

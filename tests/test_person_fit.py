"""The person fit (monocap.refine.fit_person) after a sequence method, on a walker the basis never saw.

The shipped ``walk`` basis holds no subject-35 trial; the demo walk is subject 35's 35_01, so this
is the unseen-subject case of ``monocap bench unseen`` on one walk.
"""
import pytest

from monocap.cli import main
from monocap.data import demo_walk
from monocap.io.npz import load_monocap_npz, save_monocap_npz
from monocap.methods import reconstruct_pca, reconstruct_pca_periodic
from monocap.metrics import bone_length_std, pa_mpjpe
from monocap.refine import PERSON_FIT, fit_person, person_fit_config
from monocap.simulate import simulate_observations


@pytest.mark.parametrize("fn", [reconstruct_pca, reconstruct_pca_periodic])
def test_person_fit_lowers_the_error_of_the_basis_on_an_unseen_walker(fn):
    P, sk = demo_walk()
    gains = []
    for seed in (0, 1):
        obs = simulate_observations(P, sk, seed=seed)
        rec = fn(obs.keypoints_2d, sk, obs.confidence, basis="walk")
        fit = fit_person(obs.keypoints_2d, sk, rec, obs.confidence)
        assert fit.diagnostics["person_fit_w_data"] == PERSON_FIT.w_data      # clean 2D: the full weight
        before, after = pa_mpjpe(rec.poses_3d, P).mean(), pa_mpjpe(fit.poses_3d, P).mean()
        gains.append(before - after)
        # one set of bone lengths for the whole sequence (the person's own)
        assert bone_length_std(fit.poses_3d, sk).mean() < 2.0        # mm
        # and the 2D explained (clean input): well under a pixel
        assert fit.diagnostics["reprojection_px"][0] < 1.0
    # measured (w_data 30): pca 27.2 -> 19.6 and 21.6 -> 14.1 mm; periodic 32.2 -> 20.3 and 29.8 -> 19.9 mm
    # (w_data 10 before 2026-12-18: 19.7, 12.8; 20.4, 16.6)
    assert min(gains) > 4.0, gains


def test_reconstruct_person_fit_on_the_command_line(tmp_path):
    P, sk = demo_walk()
    obs = simulate_observations(P, sk, seed=0)
    inp = tmp_path / "in.npz"
    save_monocap_npz(inp, keypoints_2d=obs.keypoints_2d, confidence=obs.confidence, skeleton=sk, fps=30.0)
    errs = {}
    for flag in ([], ["--person-fit"]):
        out = tmp_path / f"out{len(flag)}.npz"
        assert main(["reconstruct", str(inp), "--method", "pca", "--basis", "walk", *flag, "-o", str(out)]) == 0
        errs[len(flag)] = float(pa_mpjpe(load_monocap_npz(out)["poses_3d"], P).mean())
    assert errs[1] < errs[0] - 4.0, errs
    # single-frame lifters are refused before any work
    assert main(["reconstruct", str(inp), "--method", "repnet", "--person-fit", "-o", str(tmp_path / "r.npz")]) == 2
    assert not (tmp_path / "r.npz").exists()


def test_the_tie_to_the_2d_loosens_with_its_noise():
    P, sk = demo_walk()
    w = [person_fit_config(simulate_observations(P, sk, seed=0, noise_pct=n).keypoints_2d, None, 140.0).w_data
         for n in (0.0, 2.0, 5.0, 10.0)]
    assert w[0] == PERSON_FIT.w_data and w[0] >= w[1] > w[2] > w[3] > 0, w
    assert 0.2 < w[2] < 3.0, w          # the range that was best at 5 % noise on the tuning subjects

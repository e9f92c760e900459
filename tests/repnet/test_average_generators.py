"""tools/average_generators.py: weight averaging of the generators of one RepNet run."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")

from monocap.errors import InputError  # noqa: E402
from monocap.repnet.model import PoseCameraNet, RepNetConfig  # noqa: E402
from monocap.repnet.store import load_model, save_checkpoint, save_model  # noqa: E402
from monocap.repnet.model import Critic  # noqa: E402
from monocap.skeleton import get_skeleton  # noqa: E402

SK = get_skeleton("h36m17")
TINY = RepNetConfig(num_joints=17, hidden=16, critic_hidden=8, kcs_hidden=8)
_spec = importlib.util.spec_from_file_location("average_generators",
                                               Path(__file__).resolve().parents[2] / "tools" / "average_generators.py")
tool = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tool)


def _checkpoint(path, seed, step):
    torch.manual_seed(seed)
    gen, critic = PoseCameraNet(TINY), Critic(TINY, SK.C)
    opt_g, opt_d = torch.optim.Adam(gen.parameters()), torch.optim.Adam(critic.parameters())
    save_checkpoint(path, gen, critic, opt_g, opt_d, torch.Generator(), skeleton=SK, ignored_joints=(),
                    position={"step": step, "elapsed_s": 0.0}, info={})
    return gen


def test_uniform_and_exponential_weights(tmp_path):
    gens = [_checkpoint(tmp_path / f"c{s}.ckpt", seed=s, step=1000 * s) for s in (1, 2, 3)]
    paths = [str(tmp_path / f"c{s}.ckpt") for s in (1, 2, 3)]
    net, header, facts = tool.average_generators(paths)
    assert facts["steps"] == [1000, 2000, 3000] and header["position"]["step"] == 3000
    for k, v in net.state_dict().items():
        torch.testing.assert_close(v, sum(g.state_dict()[k] for g in gens) / 3)
    net, _, facts = tool.average_generators(paths, half_life=1000.0)
    w = [0.25, 0.5, 1.0]
    assert facts["weights"] == pytest.approx([x / sum(w) for x in w])
    for k, v in net.state_dict().items():
        torch.testing.assert_close(v, sum(wi * g.state_dict()[k] for wi, g in zip(w, gens)) / sum(w))
    # the CLI writes a loadable model file that names what it averaged, and refuses to overwrite an input
    out = tmp_path / "avg.safetensors"
    argv, sys.argv = sys.argv, ["average_generators.py", *paths, "-o", str(out)]
    try:
        assert tool.main() == 0
        sys.argv = ["average_generators.py", *paths, "-o", paths[0]]
        with pytest.raises(SystemExit, match="is one of the input files"):
            tool.main()
    finally:
        sys.argv = argv
    back, h = load_model(out)
    assert h["info"]["averaged"]["files"] == ["c1.ckpt", "c2.ckpt", "c3.ckpt"]


def test_bad_inputs(tmp_path):
    torch.manual_seed(0)
    save_model(tmp_path / "m.safetensors", PoseCameraNet(TINY), skeleton=SK)
    _checkpoint(tmp_path / "c.ckpt", seed=1, step=5)
    with pytest.raises(InputError, match="no training step"):
        tool.average_generators([str(tmp_path / "m.safetensors"), str(tmp_path / "c.ckpt")], half_life=10.0)
    other = RepNetConfig(num_joints=17, hidden=32, critic_hidden=8, kcs_hidden=8)
    save_model(tmp_path / "o.safetensors", PoseCameraNet(other), skeleton=SK)
    with pytest.raises(InputError, match="different network"):
        tool.average_generators([str(tmp_path / "m.safetensors"), str(tmp_path / "o.safetensors")])
    with pytest.raises(InputError, match="no files"):
        tool.average_generators([])

"""monocap.lifters: each lifter package registers its own file format, one function opens any lifter
file, the packages import nothing above them, and the registry stays torch-free."""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "monocap"


def _imports(path: Path, package: str) -> set[str]:
    """Every monocap module a file imports (lazy imports in functions included), absolute."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                out.add(".".join(base + ([node.module] if node.module else [])))
            elif node.module:
                out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return {m for m in out if m.split(".")[0] == "monocap"}


@pytest.mark.parametrize("package, above", [
    ("repnet", ("monocap.supervised", "monocap.lifters", "monocap.registry", "monocap.pipeline", "monocap.cli",
                "monocap.lifting", "monocap.bench", "monocap.batch")),
    ("supervised", ("monocap.lifters", "monocap.registry", "monocap.pipeline", "monocap.cli", "monocap.lifting",
                    "monocap.bench", "monocap.batch")),
])
def test_lifter_packages_import_nothing_above_them(package, above):
    bad = [f"{p.name}: {m}" for p in sorted((PKG / package).glob("*.py"))
           for m in sorted(_imports(p, f"monocap.{package}"))
           if any(m == a or m.startswith(a + ".") for a in above)]
    assert not bad, bad


def test_the_registry_imports_no_torch_and_lifters_say_they_need_it():
    """Without torch (an ImportError for it, as without the package) the registry still imports,
    and both lifters raise the InputError that names the method and the install line."""
    code = ("import sys; sys.modules['torch'] = None\n"
            "import numpy as np\n"
            "from monocap.registry import METHODS\n"
            "from monocap.errors import InputError\n"
            "from monocap.skeleton import get_skeleton\n"
            "assert 'safetensors' not in sys.modules\n"
            "for name in ('repnet', 'supervised'):\n"
            "    try:\n"
            "        METHODS[name](np.zeros((2, 17, 2)), get_skeleton('h36m17'))\n"
            "    except InputError as e:\n"
            "        print(e)\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert len(lines) == 2
    for name, line in zip(("repnet", "supervised"), lines):
        assert line.startswith(f"--method {name} needs PyTorch (") and line.endswith("pip install torch==2.13.0")


torch = pytest.importorskip("torch")


def test_each_package_registers_the_format_it_writes(tmp_path):
    from monocap.data import demo_walk
    from monocap.lifters import lifter_formats, load_lifter
    from monocap.repnet import store as repnet_store
    from monocap.repnet.lift import RepNetLifter
    from monocap.repnet.model import PoseCameraNet, RepNetConfig
    from monocap.supervised import store as supervised_store
    from monocap.supervised.lift import SupervisedLifter
    from monocap.supervised.model import SupervisedConfig, SupervisedNet
    assert lifter_formats() == {repnet_store.FORMAT: RepNetLifter, supervised_store.FORMAT: SupervisedLifter}
    sk = demo_walk()[1]
    torch.manual_seed(0)
    repnet_store.save_model(tmp_path / "r.safetensors", PoseCameraNet(RepNetConfig(num_joints=17, hidden=16)),
                            skeleton=sk)
    supervised_store.save_supervised(tmp_path / "s.safetensors",
                                     SupervisedNet(SupervisedConfig(num_joints=17, hidden=16, blocks=1)), skeleton=sk)
    for name, cls in (("r", RepNetLifter), ("s", SupervisedLifter)):
        lf = load_lifter(tmp_path / f"{name}.safetensors")
        assert type(lf) is cls and lf.header["format"] == cls.load(tmp_path / f"{name}.safetensors").header["format"]
        assert load_lifter(tmp_path / f"{name}.safetensors") is lf          # cached
    from monocap.errors import InputError
    with pytest.raises(InputError, match="format 'monocap-repnet'"):
        SupervisedLifter.load(tmp_path / "r.safetensors")                  # each class opens its own format only
    with pytest.raises(InputError, match="format 'monocap-supervised'"):
        RepNetLifter.load(tmp_path / "s.safetensors")


def test_an_unregistered_format_is_refused_naming_the_registered_ones(tmp_path):
    import json

    from safetensors.torch import save_file

    from monocap.errors import InputError
    from monocap.lifters import load_lifter
    other = tmp_path / "other.safetensors"
    save_file({"w": torch.zeros(3)}, str(other), metadata={"monocap": json.dumps({"format": "monocap-x", "version": 1})})
    with pytest.raises(InputError, match="format 'monocap-x', expected 'monocap-repnet' or 'monocap-supervised'"):
        load_lifter(other)

"""The audit's cases (issue: hardening): each bad input or fault ends in one clear line."""
from __future__ import annotations

import json
import os
import signal

import numpy as np
import pytest
from conftest import assert_clean_failure, run_cli, snapshot

from monocap.data import demo_walk
from monocap.io.npz import save_monocap_npz
from monocap.skeleton import get_skeleton


# ----------------------------------------------------------------------------- outputs
@pytest.mark.parametrize("out, words", [
    ("nodir/x.npz", "does not exist"),
    ("", "empty"),
    ("/proc/monocap-x.npz", "cannot write"),
    (".", "is a folder"),
])
def test_demo_output_checked_before_the_work(workdir, capsys, out, words):
    assert_clean_failure(["demo", "-o", out], capsys, workdir, contains=words)


@pytest.mark.parametrize("out, words", [("sub", "is a folder"), ("nodir/o.npz", "does not exist"), ("", "empty"),
                                        ("in.npz", "input"), ("/proc/o.npz", "cannot write")])
def test_reconstruct_output_checked(workdir, capsys, out, words):
    (workdir / "sub").mkdir()
    assert_clean_failure(["reconstruct", "in.npz", "-o", out], capsys, workdir, contains=words)


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root writes into read-only folders")
def test_unwritable_output_folder(workdir, capsys):
    ro = workdir / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        assert_clean_failure(["reconstruct", "in.npz", "-o", "ro/x.npz"], capsys, workdir, contains="cannot write")
    finally:
        ro.chmod(0o755)


def test_lift_output_that_is_a_file(workdir, capsys):
    (workdir / "afile").write_text("x")
    assert_clean_failure(["lift", "in.npz", "-o", "afile", "--method", "mean-pose"], capsys, workdir,
                         contains="not a folder")


def test_disk_full_is_one_line(workdir, capsys, monkeypatch):
    import errno

    import monocap.io.atomic as atomic

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(atomic.os, "fsync", full)
    line = assert_clean_failure(["reconstruct", "in.npz", "--method", "mean-pose", "-o", "o.npz"], capsys, workdir)
    assert "No space left on device" in line


# ----------------------------------------------------------------------------- option ranges
@pytest.mark.parametrize("argv", [
    ["reconstruct", "in.npz", "-o", "o.npz", "--lam", "-1"],
    ["reconstruct", "in.npz", "-o", "o.npz", "--length-slack", "-1"],
    ["reconstruct", "in.npz", "-o", "o.npz", "--gamma", "inf"],
    ["reconstruct", "in.npz", "-o", "o.npz", "--gamma", "nan"],
    ["reconstruct", "in.npz", "-o", "o.npz", "--iterations", "0"],
    ["reconstruct", "in.npz", "-o", "o.npz", "--iterations", "2.5"],
    ["reconstruct", "in.npz", "-o", "o.npz", "--method", "pca", "--beta", "-3"],
    ["reconstruct", "in.npz", "-o", "o.npz", "--method", "pca", "--basis-k", "0"],
    ["reconstruct", "in.npz", "-o", "o.npz", "--method", "nonsense"],
    ["lift", "in.npz", "-o", "out", "--focal", "-100"],
    ["lift", "in.npz", "-o", "out", "--focal", "0"],
    ["lift", "in.npz", "-o", "out", "--fps", "-30"],
    ["demo", "--missing", "1.5"],
    ["demo", "--noise", "-1"],
    ["demo", "--seed", "-1"],
    ["classify", "in.npz", "--basis", "walk", "--window", "1"],
    ["classify", "in.npz", "--basis", "walk", "--threshold", "0"],
    ["basis", "fit", "gt.npz", "-k", "0", "-o", "b.npz"],
    ["train", "repnet", "--h36m", ".", "-o", "m.safetensors", "--lr", "-1"],
    ["train", "repnet", "--h36m", ".", "-o", "m.safetensors", "--batch-size", "1"],
    ["train", "supervised", "--h36m", ".", "-o", "m.safetensors", "--dropout", "1"],
    ["plot", "skeletons", "in.npz", "-o", "p.png", "--frames", "0"],
])
def test_meaningless_option_values_are_refused(workdir, capsys, argv):
    line = assert_clean_failure(argv, capsys, workdir)
    assert "argument" in line or "invalid choice" in line


# ----------------------------------------------------------------------------- methods and diagnostics
@pytest.mark.parametrize("method", ["bregler", "akhter-dct", "dai"])
def test_reconstruct_reports_every_method(workdir, capsys, method):
    rc, err = run_cli(["reconstruct", "in.npz", "--method", method, "-o", f"{method}.npz"], capsys)
    assert rc == 0, err
    assert (workdir / f"{method}.npz").is_file()


def test_demo_dai(workdir, capsys):
    rc, err = run_cli(["demo", "--method", "dai"], capsys)
    assert rc == 0, err


# ----------------------------------------------------------------------------- evaluate
def test_evaluate_compares_skeletons(workdir, capsys):
    """Same shape (17 joints), other skeleton: refused, not scored joint against unrelated joint."""
    save_monocap_npz(workdir / "coco.npz", poses_3d=np.random.default_rng(0).normal(size=(90, 17, 3)),
                     skeleton="coco17")
    assert_clean_failure(["evaluate", "gt.npz", "coco.npz"], capsys, workdir, contains="coco17")
    assert_clean_failure(["evaluate", "coco.npz", "gt.npz"], capsys, workdir, contains="h36m17")
    rc, err = run_cli(["evaluate", "gt.npz", "gt.npz"], capsys)
    assert rc == 0, err


# ----------------------------------------------------------------------------- faults
def test_sigterm_during_the_write_leaves_nothing(workdir, capsys, monkeypatch):
    import monocap.io.atomic as atomic
    real = atomic.os.fsync

    def killed(fd):
        os.kill(os.getpid(), signal.SIGTERM)      # the CLI's handler raises while the temp file is open
        return real(fd)
    monkeypatch.setattr(atomic.os, "fsync", killed)
    assert_clean_failure(["reconstruct", "in.npz", "--method", "mean-pose", "-o", "o.npz"], capsys, workdir,
                         status=143, contains="terminated")


def test_ctrl_c_is_one_line_and_130(workdir, capsys, monkeypatch):
    import monocap.registry as registry

    def interrupted(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setitem(registry.METHODS, "kcs", interrupted)
    assert_clean_failure(["reconstruct", "in.npz", "-o", "o.npz"], capsys, workdir, status=130,
                         contains="interrupted")


def test_out_of_memory_is_one_line(workdir, capsys, monkeypatch):
    import monocap.registry as registry

    def oom(*a, **k):
        raise MemoryError
    monkeypatch.setitem(registry.METHODS, "kcs", oom)
    assert_clean_failure(["reconstruct", "in.npz", "-o", "o.npz"], capsys, workdir, contains="memory")


def _default_sigint():
    # what a terminal gives a command: a test runner started in the background (`cmd &` in a script)
    # has SIGINT ignored, its children inherit that, and Python then never raises KeyboardInterrupt
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_real_sigint_in_a_subprocess(workdir):
    """A real Ctrl-C in the middle of a long reconstruction: one line, exit 130, nothing written."""
    import subprocess
    import sys
    import time
    P, sk = demo_walk()
    W = np.tile(P[..., :2], (60, 1, 1))            # 5400 frames: KCS takes several seconds
    save_monocap_npz(workdir / "long.npz", keypoints_2d=W, skeleton=sk, fps=30.0)
    before = snapshot(workdir)
    proc = subprocess.Popen([sys.executable, "-m", "monocap.cli", "reconstruct", "long.npz", "-o", "o.npz",
                             "--iterations", "50"], cwd=workdir, stderr=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True, preexec_fn=_default_sigint)
    time.sleep(4.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    # 130 from main(); once in ~20 CI runs (never reproduced by hand) the child printed the line and
    # then died of the signal itself (-2), which a shell also reports as 130: both are a clean Ctrl-C
    assert proc.returncode in (130, -signal.SIGINT), err
    assert err.strip().splitlines() == ["monocap: interrupted"], err
    assert snapshot(workdir) == before


def test_bench_without_data_is_exit_2(workdir, capsys, monkeypatch):
    monkeypatch.setenv("MONOCAP_DATA", str(workdir / "no-such-folder"))
    assert_clean_failure(["bench", "kcs", "--quick"], capsys, workdir, contains="not found")


# ----------------------------------------------------------------------------- skeleton identity
def test_custom_skeleton_json_with_a_builtin_name_is_refused(workdir, capsys):
    sk = get_skeleton("h36m17")
    d = json.loads(sk.to_json())
    d["parents"] = [-1] + [0] * (sk.num_joints - 1)          # another tree under the built-in's name
    (workdir / "sk.json").write_text(json.dumps(d))
    assert_clean_failure(["reconstruct", "in.npz", "--skeleton-file", "sk.json", "-o", "o.npz"], capsys, workdir,
                         contains="h36m17")


def test_binary_skeleton_file(workdir, capsys):
    (workdir / "sk.bin").write_bytes(bytes(range(256)))
    assert_clean_failure(["reconstruct", "in.npz", "--skeleton-file", "sk.bin", "-o", "o.npz"], capsys, workdir,
                         contains="sk.bin")


@pytest.mark.parametrize("name", ["kcs", "pca", "repnet", "refine", "lsp", "video", "crossdataset", "scaling", "all"])
def test_bench_help_lists_the_benchmarks_own_options(capsys, name):
    from monocap.cli import main
    with pytest.raises(SystemExit) as e:
        main(["bench", name, "-h"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert f"usage: monocap bench {name}" in out and "--" in out.split("usage:")[1]


def test_lift_options_that_do_not_apply(workdir, capsys):
    assert_clean_failure(["lift", "in.npz", "-o", "o", "--method", "kcs", "--basis", "walk"], capsys, workdir,
                         contains="--basis applies")
    assert_clean_failure(["lift", "in.npz", "-o", "o", "--method", "kcs", "--model", "m.safetensors"], capsys,
                         workdir, contains="--model applies")


def test_an_internal_error_is_one_line_and_exit_1(workdir, capsys, monkeypatch):
    import monocap.registry as registry

    def bug(*a, **k):
        raise TypeError("something nobody expected\nsecond line")
    monkeypatch.setitem(registry.METHODS, "kcs", bug)
    line = assert_clean_failure(["reconstruct", "in.npz", "-o", "o.npz"], capsys, workdir, status=1,
                                contains="internal error")
    assert "TypeError: something nobody expected" in line and "MONOCAP_DEBUG" in line
    monkeypatch.setenv("MONOCAP_DEBUG", "1")
    with pytest.raises(TypeError):
        run_cli(["reconstruct", "in.npz", "-o", "o.npz"], capsys)

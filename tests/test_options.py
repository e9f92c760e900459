"""The methods' option dataclasses (monocap.options) against the functions they describe, and the
flags and keyword arguments the command line builds from them."""
import argparse
import dataclasses
import inspect

import pytest

from monocap.cli import build_parser
from monocap.commands.reconstruct import METHOD_OPTIONS
from monocap.errors import InputError
from monocap.options import add_method_options, flag_of, method_kwargs, non_negative, option
from monocap.registry import METHODS


@pytest.mark.parametrize("method", sorted(METHOD_OPTIONS))
def test_option_defaults_are_the_functions_keyword_defaults(method):
    """A field per keyword argument, its default the function's (a required one has none): the
    dataclass and the function cannot drift apart."""
    cls = METHOD_OPTIONS[method]
    assert dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen
    params = inspect.signature(METHODS[method]).parameters
    for f in dataclasses.fields(cls):
        assert f.name in params, f"{cls.__name__}.{f.name} is no argument of the {method} function"
        p = params[f.name]
        assert p.kind is inspect.Parameter.KEYWORD_ONLY, f.name
        if p.default is inspect.Parameter.empty:
            assert f.default is dataclasses.MISSING, f"{method}: {f.name} is required by the function"
        else:
            assert f.default == p.default and type(f.default) is type(p.default), \
                f"{cls.__name__}.{f.name} = {f.default!r}, the {method} function's default is {p.default!r}"
        assert f.metadata["help"], f"{cls.__name__}.{f.name} has no help"


def _reconstruct_args(*argv):
    return build_parser().parse_args(["reconstruct", "in.npz", "-o", "out.npz", *argv])


@pytest.mark.parametrize("argv, want", [
    (["--method", "kcs"], {}),
    (["--method", "kcs", "--lam", "0.1", "--iterations", "3", "--no-bone-step", "--camera-regime", "constant"],
     {"lam": 0.1, "iterations": 3, "bone_step": False, "camera_regime": "constant"}),
    (["--method", "pca", "--basis", "walk", "--basis-k", "4", "--relative-variance", "--gamma", "0.5"],
     {"basis": "walk", "k": 4, "relative_variance": True, "gamma": 0.5}),
    (["--method", "pca-periodic", "--basis", "run", "--offset", "--beta", "2"], {"basis": "run", "offset": True}),
    (["--method", "pca-auto", "--basis", "walk", "--beta", "2", "--basis-k", "3"], {"basis": "walk", "beta": 2.0}),
    (["--method", "supervised", "--model", "m.safetensors", "--lam", "1"], {"model": "m.safetensors"}),
    (["--method", "dai", "--lam", "1", "--basis", "walk"], {}),
])
def test_reconstruct_flags_become_the_methods_keyword_arguments(argv, want):
    """Only what was given, and only what the chosen method takes (--beta is pca's, not
    pca-periodic's; --basis-k not pca-auto's; dai takes none)."""
    args = _reconstruct_args(*argv)
    assert method_kwargs(args, args.method, METHOD_OPTIONS.get(args.method)) == want


def test_a_required_option_not_given_is_named():
    args = _reconstruct_args("--method", "pca-auto")
    with pytest.raises(InputError, match="--method pca-auto needs --basis"):
        method_kwargs(args, args.method, METHOD_OPTIONS[args.method])


def test_every_option_field_has_its_flag_on_reconstruct():
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    flags = {o for a in sub.choices["reconstruct"]._actions for o in a.option_strings}
    for method, cls in METHOD_OPTIONS.items():
        for f in dataclasses.fields(cls):
            assert flag_of(f) in flags, (method, f.name)


@dataclasses.dataclass(frozen=True)
class _A:
    x: float = option(1.0, "the x", type=non_negative)
    on: bool = option(True, "switch off", flag="--no-on")


@dataclasses.dataclass(frozen=True)
class _B:
    y: str = option(help="the y")
    x: float = option(2.0, "the x", type=non_negative)


def test_shared_flags_name_their_methods_and_defaults():
    p = argparse.ArgumentParser()
    add_method_options(p, {"a": _A, "b": _B, "c": _A})
    helps = {a.option_strings[0]: a.help for a in p._actions if a.option_strings and a.dest != "help"}
    assert helps == {"--x": "a, c: the x (default 1); b: the x (default 2)", "--no-on": "a, c: switch off",
                     "--y": "b: the y"}
    assert [a.dest for a in p._actions][1:] == ["x", "no_on", "y"]     # in order of first appearance
    with pytest.raises(SystemExit):
        p.parse_args(["--x", "-1"])


def test_one_flag_declared_with_two_types_is_refused():
    @dataclasses.dataclass(frozen=True)
    class C:
        x: bool = option(False, "x as a switch")
    with pytest.raises(TypeError, match="--x"):
        add_method_options(argparse.ArgumentParser(), {"a": _A, "c": C})

"""The README's lists of methods and options against the command line's own parser (so they cannot drift)."""
import argparse
import re
from pathlib import Path

import pytest

from monocap.cli import build_parser

README = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")


def _subparser(name):
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[name]


def _options(p):
    """Long option -> choices (or None) of parser ``p``, without -h."""
    return {max(a.option_strings, key=len): (sorted(a.choices) if a.choices else None)
            for a in p._actions if a.option_strings and "-h" not in a.option_strings}


def _section(title):
    start = README.index(title)
    return README[start:README.index("\n### ", start + len(title))]


def _paragraph(text, head):
    start = text.index(head)
    end = text.find("\n\n", start)
    return " ".join(text[start:end].split())


@pytest.mark.parametrize("command, section, head", [
    ("reconstruct", "### `monocap reconstruct` and `monocap evaluate`", "Options: "),
    ("lift", "### `monocap lift`", "**Options**"),
])
def test_readme_lists_every_option_and_choice_of_the_parser(command, section, head):
    text = _paragraph(_section(section), head)
    named = set(re.findall(r"(?<![\w-])(--[a-z0-9][a-z0-9-]*|-[qvo])\b", text))
    parser = _options(_subparser(command))
    short = {"--quiet": "-q", "--verbose": "-v", "--output": "-o"}
    want = {short.get(o, o) for o in parser}
    assert want - named == set(), f"README's {command} options miss {sorted(want - named)}"
    assert named - want == set(), f"README's {command} options name {sorted(named - want)}, which the CLI lacks"
    for opt, choices in parser.items():
        if choices and len(choices) > 2:     # every choice, written as the parser's --opt {a,b,c}
            listed = re.search(re.escape(opt) + r" (?:\{([^}]*)\}|([a-z0-9-]+(?:\|[a-z0-9-]+)+))", text)
            assert listed, f"README's {command} options do not list the choices of {opt}"
            given = listed.group(1).replace(" ", "").split(",") if listed.group(1) else listed.group(2).split("|")
            assert sorted(given) == choices, opt


def test_the_python_api_example_runs_as_written():
    """The first block of "From Python" (numpy arrays -> a reconstruction) runs and does what it says."""
    block = re.search(r"```python\n(.*?)```", _section("### From Python"), re.S).group(1)
    env: dict = {}
    exec(compile(block, "README.md (From Python)", "exec"), env)
    rec, W = env["rec"], env["W"]
    assert rec.poses_3d.shape == (*W.shape[:2], 3)
    assert isinstance(rec.diagnostics["reprojection_px"], list)

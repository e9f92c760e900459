"""Every benchmark, once: ``monocap bench NAME`` (:mod:`monocap.cli`) and ``monocap bench all`` read it.

A benchmark is the module ``monocap.bench.NAME`` with ``build_parser()`` (its options, what
``monocap bench NAME -h`` prints) and ``run(argv) -> int``.  ``in_all`` benchmarks are the ones
``bench all`` runs, in this order, with ``full`` or ``quick`` arguments (``--workers`` added where
the module takes it); the others need models, a detector or minutes per image and print their own
docs/bench_NAME.md.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass

__all__ = ["Benchmark", "BENCHMARKS", "NAMES", "get", "in_all"]


@dataclass(frozen=True)
class Benchmark:
    """One benchmark: ``name`` (module ``monocap.bench.NAME``), the ``tables`` it reproduces (the
    help line of ``monocap bench``) and how ``bench all`` runs it."""

    name: str
    tables: str
    in_all: bool = False
    section: str = ""               # bench all: the report section of its tables without a "Table X.Y" title
    full: tuple[str, ...] = ()
    quick: tuple[str, ...] = ("--quick",)
    workers: bool = True            # the module takes --workers
    optional: bool = False          # bench all: the module may be absent
    seeds: str = ""                 # bench all: what to report when the module prints no "seeds:" line

    @property
    def module(self) -> str:
        return f"{__package__}.{self.name}"

    def load(self):
        """The benchmark's module (imported now: benchmarks pull in their methods)."""
        return importlib.import_module(self.module)

    def build_parser(self):
        """The benchmark's own argument parser (``prog`` ``monocap bench NAME``)."""
        return self.load().build_parser()

    def run(self, argv: list[str]) -> int:
        return self.load().run(list(argv))


BENCHMARKS: tuple[Benchmark, ...] = (
    Benchmark("kcs", "Table 4.2 (KCS row, baselines, NRSfM); --h36m-sh real detections", in_all=True,
              section="4.2"),
    Benchmark("pca", "Table 4.2 (row 4.1), Table 4.1 (--table41); k / beta sweeps", in_all=True, section="4.2",
              full=("--h36m", "--table41"), quick=("--quick", "--table41")),
    Benchmark("unseen", "leave-one-subject-out CMU walks (Sec. 4.1, KCS, person fit)", in_all=True,
              section="unseen", full=("--paths", "1")),
    Benchmark("repnet", "Tables 5.1, 5.2, 5.3, 5.5, 5.6 (RepNet on Human3.6M)", in_all=True, section="5.2",
              workers=False,
              seeds="Table 5.6 noise seed 0 (`--seed`); every other row is deterministic (fixed models, all frames)"),
    Benchmark("crossdataset", "RepNet against a supervised baseline on Human3.6M and CMU (cf. Table 5.4)",
              in_all=True, section="cross-dataset", workers=False, optional=True,
              seeds="CMU camera paths 0..N-1 per sequence (`--seeds`, default 20; the quick run's count is in its text)"),
    Benchmark("scaling", "runtime and peak memory against frames and batch size (no thesis table)", in_all=True,
              section="scaling", workers=False),
    Benchmark("refine", "per-frame against refined RepNet on Human3.6M S9/S11; --filters"),
    Benchmark("lsp", "BlazePose detection rate and PCK@0.2 on LSP, RepNet symmetry (needs mediapipe)"),
    Benchmark("video", "640x480 end-to-end speed of monocap lift by stage (needs mediapipe)"),
    Benchmark("batch", "monocap batch throughput (local pool, Ray) and memory per worker"),
    Benchmark("classify", "motion classification on a spliced walk + jump + walk (Sec. 4.1.6.9)"),
    Benchmark("all", "every in-all benchmark into one report, docs/RESULTS.md; --quick, --check"),
)
NAMES = tuple(b.name for b in BENCHMARKS)


def get(name: str) -> Benchmark:
    """The benchmark ``name``; a ``KeyError`` naming the known ones otherwise."""
    for b in BENCHMARKS:
        if b.name == name:
            return b
    raise KeyError(f"unknown benchmark {name!r}; choose from {', '.join(NAMES)}")


def in_all() -> tuple[Benchmark, ...]:
    """The benchmarks ``monocap bench all`` runs, in report order."""
    return tuple(b for b in BENCHMARKS if b.in_all)

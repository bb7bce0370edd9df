"""Shared fixtures and hypothesis strategies: random valid tissues, a tiny tensile run, and
fresh Python processes for what a test cannot do in its own (aborts, hangs, backends)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings
from hypothesis import strategies as st

import tissue

settings.register_profile("ci", max_examples=40, deadline=None)
settings.register_profile("long", max_examples=2000, deadline=None)
settings.load_profile("ci")

KAPPA, CHI = 0.16, 3.7
ROOT = Path(__file__).resolve().parents[1]
#: A child Python's environment: unbuffered, so a test reads what it printed before it died.
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}
#: A tensile test of a few seconds with three snapshots, for tests that only read its result.
TINY = dict(length=8, width=4, step=0.02, max_stretch=2.0, snapshot_stretches=(1.0, 1.3, 1.6))


def python_child(code: str, timeout: float = 120, **kw) -> subprocess.CompletedProcess:
    """``code`` (dedented) run in a fresh Python; its exit status and output, whatever they are."""
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=timeout, env=ENV, **kw
    )


def python_ok(code: str, timeout: float = 300) -> subprocess.CompletedProcess:
    """``code`` (dedented) run in a fresh Python from the repository's root, which must succeed."""
    p = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, cwd=ROOT, timeout=timeout
    )
    assert p.returncode == 0, p.stderr[-3000:]
    return p


@pytest.fixture(scope="session")
def tiny_run() -> tissue.StretchResult:
    """The :data:`TINY` tensile test, run once for every test that reads it."""
    return tissue.uniaxial_stretch(**TINY)


def perturbed(t: tissue.Tissue, amp: float, seed: int) -> tissue.Tissue:
    rng = np.random.default_rng(seed)
    t.vertices = t.vertices + rng.uniform(-amp, amp, size=(t.n_vertices, 2))
    return t


@st.composite
def hex_patches(draw, max_side: int = 7, perturb: bool = True) -> tissue.Tissue:
    cols = draw(st.integers(1, max_side))
    rows = draw(st.integers(1, max_side))
    t = tissue.hexagonal_patch(cols, rows)
    if perturb:
        t = perturbed(t, draw(st.floats(0.0, 0.12)), draw(st.integers(0, 2**31)))
    return t


@st.composite
def voronoi_tissues(draw, max_cells: int = 80) -> tissue.Tissue:
    n = draw(st.integers(4, max_cells))
    aspect = draw(st.sampled_from([1.0, 2.0, 3.0, 4.0]))
    return tissue.voronoi_tissue(n, aspect, seed=draw(st.integers(0, 2**31)), lloyd=draw(st.integers(0, 2)))


def random_tissues(max_side: int = 7, max_cells: int = 80):
    return st.one_of(hex_patches(max_side), voronoi_tissues(max_cells))


@pytest.fixture
def strip() -> tissue.Tissue:
    return tissue.hexagonal_strip(8, 4)

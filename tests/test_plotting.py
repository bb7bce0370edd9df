"""Figures: returned as matplotlib Figures and saved on request, the backend never changed."""

from __future__ import annotations

import numpy as np
import pytest

import tissue
from conftest import python_ok
from tissue.errors import InvalidParameterError


def test_figures_are_returned_and_saved_on_request(tiny_run, tmp_path):
    from matplotlib.figure import Figure

    from tissue import plotting

    fig = plotting.fig2(tiny_run)
    assert isinstance(fig, Figure) and not list(tmp_path.iterdir())
    letters = [ax.get_title(loc="left") for ax in fig.axes if ax.get_title(loc="left")]
    assert letters == ["(a)", "(b)"]
    assert isinstance(plotting.fig3(tiny_run, tmp_path / "f3.svg"), Figure)
    assert (tmp_path / "f3.svg").read_text().lstrip().startswith("<?xml")
    # Every legend entry of Fig 2b is something drawn.
    ax = fig.axes[-1]
    drawn = {h.get_label() for h in ax.get_lines()}
    assert {t.get_text() for t in ax.get_legend().get_texts()} <= drawn


def test_plotting_never_changes_the_backend():
    p = python_ok("""
        import sys
        import matplotlib
        matplotlib.use("svg")                      # a non-Agg backend, chosen by the user
        import tissue
        from tissue import plotting
        r = tissue.uniaxial_stretch(length=6, width=3, step=0.05, max_stretch=1.6, snapshot_stretches=(1.0, 1.5))
        plotting.fig2(r); plotting.fig3(r); plotting.constitutive(0.16, 3.7)
        t = tissue.hexagonal_strip(6, 3)
        t.plot(); png = t._repr_png_()
        assert png[:8] == b"\\x89PNG\\r\\n\\x1a\\n"
        print(matplotlib.get_backend(), "matplotlib.pyplot" in sys.modules)
    """)
    assert p.stdout.split() == ["svg", "False"]


def test_tissue_plot_colours_cells_by_values_or_one_colour():
    from matplotlib.figure import Figure

    t = tissue.hexagonal_strip(6, 3)
    ax = t.plot(color=t.areas())
    assert isinstance(ax.figure, Figure)
    assert np.allclose(ax.collections[-1].get_array(), t.areas())
    ax = t.plot(color="tab:blue")
    assert ax.collections[-1].get_array() is None
    with pytest.raises(InvalidParameterError, match="color has 2 values"):
        t.plot(color=[1.0, 2.0])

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


# --------------------------------------------------------------------------- what a reviewer checks


def _texts(fig):
    from matplotlib.text import Text

    fig.draw_without_rendering()  # lays the figure out
    hidden = {  # the tick labels of axes drawn without their axes (tissue panels)
        id(t) for ax in fig.axes if not ax.axison for t in [*ax.get_xticklabels(), *ax.get_yticklabels()]
    }
    return [t for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip() and id(t) not in hidden]


def test_figure_text_is_inside_its_axes_and_on_one_font_scale(tiny_run):
    """Every stage name lies inside panel (b), every text of Figs 2 and 3 inside the figure, and
    their sizes are the font scale's (plotting.FONT), the colourbars' ticks included."""
    from tissue import plotting

    for fig in (plotting.fig2(tiny_run), plotting.fig3(tiny_run)):
        texts = _texts(fig)
        box = fig.bbox
        sizes = {t.get_fontsize() for t in texts}
        assert sizes <= set(plotting.FONT.values()), sizes
        ticks = {id(t) for ax in fig.axes for t in [*ax.get_xticklabels(), *ax.get_yticklabels()]}
        for t in texts:
            if id(t) in ticks:  # (matplotlib keeps labels of ticks out of view, undrawn)
                continue
            e = t.get_window_extent()
            assert e.x0 >= box.x0 - 1 and e.x1 <= box.x1 + 1, t.get_text()
    ax = plotting.fig2(tiny_run).axes[-1]
    ax.figure.draw_without_rendering()
    inside = ax.get_window_extent()
    names = [t for t in ax.texts if t.get_text() in plotting.STAGE_COLOURS]
    assert {t.get_text() for t in names} == set(tiny_run.summary["stages"])
    for t in names:
        e = t.get_window_extent()
        assert inside.x0 <= e.x0 and e.x1 <= inside.x1 and inside.y0 <= e.y0 and e.y1 <= inside.y1, t.get_text()


def test_stage_shading_follows_the_summary_and_the_rupture_shows(tiny_run):
    """The shaded bands are the summary's stages (the failure band runs to the axes' edge, past
    the rupture), the axes reach past the rupture and below s = 0, and the rupture is marked."""
    from tissue import plotting

    sm = tiny_run.summary
    assert sm["ruptured"]
    ax = plotting.stress_curve(plotting.figure().subplots(), tiny_run)
    lam_end = float(tiny_run.curve["stretch"][-1])
    x0, x1 = ax.get_xlim()
    assert x1 > lam_end + 0.02 * (lam_end - 1) and ax.get_ylim()[0] < 0
    bands = sorted((p.get_x(), p.get_x() + p.get_width()) for p in ax.patches)
    want = sorted((a, x1 if k == "failure" else b) for k, (a, b) in sm["stages"].items())
    np.testing.assert_allclose(bands, want)
    assert any(line.get_label().startswith("rupture") for line in ax.get_lines())


def test_tissue_panels_have_a_scale_bar(tiny_run):
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    from tissue import plotting

    def bars(fig):
        return [a for ax in fig.axes for a in ax.artists if isinstance(a, AnchoredSizeBar)]

    assert len(bars(plotting.fig2(tiny_run))) == 1  # one length scale for every snapshot
    assert len(bars(plotting.fig3(tiny_run))) == 2
    assert [plotting.bar_length(x) for x in (4.0, 13.0, 46.0, 95.0)] == [0.5, 2.0, 5.0, 10.0]


def test_fig3_panels_name_their_stretch(tiny_run):
    from tissue import plotting

    fig = plotting.fig3(tiny_run)
    titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
    assert len(titles) == 2 and all(r"$\lambda$ = " in t for t in titles)
    assert "shear stress" in titles[1]


def test_snapshot_layout_follows_the_strip_aspect():
    """A long strip's snapshots stack in one column; a square strip's (a 20 x 20 strip, its
    stretched snapshots 45 wide and 21 tall) go into a grid, so panel (a) stays under 6 inches
    instead of the 3236 px-tall figure of one column."""
    from tissue import plotting

    assert plotting._snapshot_columns([11.6] * 6, 71.0, 5.8, 6.0) == 1  # the default 30 x 10 strip
    cols = plotting._snapshot_columns([22.0] * 6, 45.0, 5.8, 6.0)
    assert cols >= 2
    rows = -(-6 // cols)
    assert rows * 22.0 * 5.8 / cols / 45.0 <= 6.0


def test_square_strip_figures_are_not_tall(tmp_path):
    from tissue import plotting

    r = tissue.uniaxial_stretch(length=6, width=6, step=0.02, max_stretch=1.7, snapshot_stretches=(1.0, 1.3, 1.6))
    for fig in (plotting.fig2(r), plotting.fig3(r)):
        w, h = fig.get_size_inches()
        assert h <= 1.6 * w, (w, h)


def test_movie_scale_shows_the_neck_and_its_text_reads():
    """The movie's sigma_xx scale ends at the 99th percentile before the stiffening (the
    stiffened strip's stresses, three times higher, no longer set it), and its text is the
    font scale times MOVIE_FONT_SCALE (>= 10 pt: about 12 px at 90 dpi)."""
    from tissue import plotting

    def frame(stretch, sxx):
        return {"stretch": stretch, "cell_stress": np.full((10, 2, 2), sxx)}

    class Run:
        summary = {"stages": {"elastic": [1.0, 1.5], "propagation": [1.5, 2.4], "stiffening": [2.4, 3.0]}}

    frames = [frame(1.2, 0.02), frame(2.0, 0.06), frame(2.8, 0.2)]
    assert plotting.movie_vmax(Run(), frames) == pytest.approx(0.06)
    Run.summary = {"stages": {"elastic": [1.0, 1.5], "propagation": [1.5, 3.0]}}
    assert plotting.movie_vmax(Run(), frames) == pytest.approx(0.2, rel=0.05)
    assert plotting.FONT["small"] * plotting.MOVIE_FONT_SCALE >= 10


def test_movie_text_is_on_the_movie_font_scale(tiny_run):
    from tissue import plotting

    images = plotting.movie_frames(tiny_run, dpi=40)
    next(images)
    sizes = {t.get_fontsize() for t in _texts(images.gi_frame.f_locals["fig"])}
    assert min(sizes) >= plotting.FONT["small"] * plotting.MOVIE_FONT_SCALE, sizes
    images.close()


def test_constitutive_legend_leaves_s_T_and_its_label_in_view():
    from tissue import plotting

    ax = plotting.constitutive(0.16, 3.7)
    ax.figure.draw_without_rendering()
    legend = ax.get_legend().get_window_extent()
    (label,) = [t for t in ax.texts if t.get_text() == "$s_T$"]
    assert not legend.overlaps(label.get_window_extent())

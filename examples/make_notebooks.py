"""Write the example notebooks (examples/*.ipynb) from the cells below, without outputs:
``python examples/make_notebooks.py``. tests/test_notebooks.py executes them."""

from __future__ import annotations

import argparse
from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).resolve().parent

QUICKSTART = [
    (
        "md",
        """# Quick start: a tissue, its mechanics, a tensile test

`tissue` simulates epithelial sheets with the vertex model of He & Xue (*Necking of epithelial
tissues with cellular topological transition*). Units: areas in A0, lengths in sqrt(A0),
stresses in K_A A0, tension positive. This notebook runs in a few seconds: the strips are tiny.""",
    ),
    (
        "code",
        """import tissue

t = tissue.hexagonal_strip(length=12, width=5)   # unit-area hexagons, flats across x
t.relax(kappa=0.16, chi=3.7)                      # FIRE to max |F| < 1e-8
t                                                 # a Tissue displays as a drawing in Jupyter""",
    ),
    (
        "code",
        """print(repr(t))
ax = t.plot(color=t.areas(), cmap="viridis")      # one number per cell, or one colour
ax.collections[-1].get_array()[:5]""",
    ),
    (
        "md",
        """## A tensile test

`uniaxial_stretch` grips the ends, stretches step by step and relaxes with T1 transitions after
each step. `progress=True` shows a bar here (and a log line every 5 % in a batch job).""",
    ),
    (
        "code",
        """result = tissue.uniaxial_stretch(length=8, width=4, step=0.01, max_stretch=2.0, progress=True)
result                                            # a short summary, not the arrays""",
    ),
    (
        "code",
        """curve = result.curve_frame()                     # pandas, optional dependency
curve[["stretch", "stress", "t1_count"]].iloc[::20]""",
    ),
    (
        "code",
        """from tissue import plotting

fig = plotting.fig2(result)                       # a matplotlib Figure; pass a path to also save it
fig""",
    ),
    ("md", "## The theory beside it"),
    (
        "code",
        """pred = tissue.theory.necking(kappa=0.16, chi=3.7, d_t=0.1)
{k: round(v, 4) for k, v in pred.as_dict().items() if isinstance(v, float)}""",
    ),
    (
        "code",
        """import matplotlib

backend = matplotlib.get_backend()
fig = plotting.constitutive(0.16, 3.7).figure    # Fig 5b: the curve and its Maxwell line
assert matplotlib.get_backend() == backend       # plotting never switches the backend
fig""",
    ),
]

CUSTOM_SCENE = [
    (
        "md",
        """# A custom loading with `Scene`

`uniaxial_stretch` is one protocol. A `Scene` is the engine's front for any other: name vertex
groups, hold or move them, and `solve()` to equilibrium with T1 transitions. Here: a strip
sheared by moving its top edge along x while the bottom edge is held, the tissue built from
shapely polygons (a Voronoi tiling).""",
    ),
    (
        "code",
        """import numpy as np
import shapely
from shapely.geometry import MultiPoint, box

import tissue

# 40 random seeds in a 10 x 4 rectangle, their Voronoi cells clipped to it by shapely: every
# cell is computed on its own, so neighbours' shared corners differ by round-off, which
# merge_tol merges into one vertex.
rng = np.random.default_rng(1)
frame = box(0, 0, 10, 4)
seeds = MultiPoint(rng.random((40, 2)) * [10, 4])
cells = [c.intersection(frame) for c in shapely.voronoi_polygons(seeds, extend_to=frame).geoms]
t = tissue.Tissue.from_shapely(cells, merge_tol=1e-9)
t""",
    ),
    (
        "code",
        """scene = tissue.Scene(t, kappa=0.16, chi=3.7, t1=True, tol=1e-8)
y = t.vertices[:, 1]
scene.set_group("bottom", np.flatnonzero(y < 1e-9))   # the corners on the frame's lower side
scene.set_group("top", np.flatnonzero(y > 4 - 1e-9))
scene.fix_group("bottom", True, True)                 # both edges clamped in x and y
scene.fix_group("top", True, True)
scene.solve()                                         # relax in the clamps (short edges transformed)
t""",
    ),
    (
        "code",
        """width, height = 10.0, 4.0
rows = []
for step in range(1, 13):
    scene.move_group("top", 0.05 * height)            # 5 % shear strain per step
    report = scene.solve(step, load=0.05 * step)
    fx = scene.reaction("top")[0]                      # the force holding the top edge
    rows.append((0.05 * step, fx / width, report["transitions"]))
gamma, shear_stress, t1s = map(np.array, zip(*rows))
print(f"{t1s.sum()} transitions while shearing; shear stress at gamma = {gamma[-1]:.2f}: {shear_stress[-1]:.4f} K_A A0")""",
    ),
    (
        "code",
        """from matplotlib.colors import TwoSlopeNorm

from tissue import plotting

fig = plotting.figure(figsize=(7, 3), layout="constrained")
ax1, ax2 = fig.subplots(1, 2, width_ratios=[1, 1.6])
ax1.plot(gamma, shear_stress, "o-", ms=3)
ax1.set_xlabel(r"shear strain $\\gamma$")
ax1.set_ylabel(r"shear stress ($K_A A_0$)")
plotting.panel_letter(ax1, "a")
tau = t.cell_stress(0.16, 3.7)[:, 0, 1]
lim = float(np.abs(tau).max())
t.plot(ax2, tau, cmap="RdBu_r", norm=TwoSlopeNorm(0, -lim, lim))   # sign matters: diverging
fig.colorbar(ax2.collections[-1], ax=ax2, label=r"$\\sigma_{xy}$ ($K_A A_0$)")
plotting.panel_letter(ax2, "b")
fig""",
    ),
    (
        "code",
        """events = scene.events()
{str(k): int(np.count_nonzero(events["kind"] == k)) for k in np.unique(events["kind"])}""",
    ),
    (
        "code",
        """polygons = t.to_shapely()                       # and back out, one Polygon per cell
sum(p.area for p in polygons), t.areas().sum()""",
    ),
]

DASK_ENSEMBLE = [
    (
        "md",
        """# An ensemble of disordered strips on a Dask cluster

`tissue.disorder.ensemble` (and any `tissue.sweep.run`) takes a `dask.distributed.Client` as
its executor. Each worker's engine threads are set from the worker's own thread count, so two
single-threaded workers use two cores, not two times all of them. On a real cluster, connect
with `Client("tcp://scheduler:8786")`, or from the shell: `tissue ensemble --scheduler ADDRESS`.""",
    ),
    (
        "code",
        """from distributed import Client, LocalCluster

import tissue

cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
client = Client(cluster)
client""",
    ),
    (
        "code",
        """table = tissue.disorder.ensemble(4, n_cells=24, aspect=2.0, step=0.02, max_stretch=1.6,
                                 executor=client, progress=False)
table                                             # SweepTable: rows, ok / failed""",
    ),
    (
        "code",
        """frame = table.to_pandas()
frame[["seed", "n_cells", "lambda_T", "s_T", "status"]]""",
    ),
    (
        "code",
        """client.close()
cluster.close()""",
    ),
]


def write(path: Path, cells: list[tuple[str, str]]) -> Path:
    """One notebook, cell ids numbered so that writing it again gives the same file."""
    nb = new_notebook(
        cells=[
            new_markdown_cell(src, id=f"cell-{i}") if kind == "md" else new_code_cell(src, id=f"cell-{i}")
            for i, (kind, src) in enumerate(cells)
        ]
    )
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(nb, path)
    return path


NOTEBOOKS = {"quickstart.ipynb": QUICKSTART, "custom_scene.ipynb": CUSTOM_SCENE, "dask_ensemble.ipynb": DASK_ENSEMBLE}

if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=HERE, help="folder to write into (default: examples/)")
    out = ap.parse_args().out
    out.mkdir(parents=True, exist_ok=True)
    for name, cells in NOTEBOOKS.items():
        print(write(out / name, cells))

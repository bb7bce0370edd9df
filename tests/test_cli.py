"""The `tissue` command: help and version from `python -m tissue`, the exit status of a run that
stops early."""

from __future__ import annotations

import subprocess
import sys

import tissue
from conftest import ROOT
from tissue.errors import NumericalError


def test_python_m_tissue_prints_help_and_version():
    p = subprocess.run([sys.executable, "-m", "tissue"], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0 and "usage: tissue" in p.stdout and "ensemble" in p.stdout
    p = subprocess.run([sys.executable, "-m", "tissue", "--version"], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0 and p.stdout.strip() == f"tissue {tissue.__version__}"


def test_stretch_that_stops_early_exits_1_and_keeps_its_data(tmp_path, monkeypatch, capsys):
    from tissue import cli, tensile

    def fail(self):
        raise NumericalError("cell 3 inverted (area -1e-3) after 10 iterations")

    monkeypatch.setattr(tensile._Run, "_advance", fail)
    rc = cli.main(["stretch", "--length", "4", "--width", "2", "--no-figures", "--quiet", "--out", str(tmp_path)])
    assert rc == 1
    err = capsys.readouterr().err
    assert "stopped early" in err and "step 1" in err and len(err.strip().splitlines()) == 1
    assert (tmp_path / "curve.csv").exists() and (tmp_path / "summary.json").exists()

"""Every notebook runs top to bottom (shortened: CDPR_NOTEBOOK_FAST=1) and is kept without outputs in git."""

from __future__ import annotations

import pathlib

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted(pathlib.Path(__file__).resolve().parent.parent.joinpath("notebooks").glob("*.ipynb"))


SHIPPED = [
    "01_robot_and_kinematics",
    "02_workspace_and_tensions",
    "03_trajectories",
    "04_simulation_meshcat",
    "05_calibration",
    "06_brick_laying_build",
    "07_experiments_sweeps",
    "08_open_station",
]


def test_the_shipped_notebooks_are_all_there_each_opening_with_its_title():
    assert [p.stem for p in NOTEBOOKS] == SHIPPED
    for path in NOTEBOOKS:
        first = nbformat.read(path, as_version=4).cells[0]
        assert first.cell_type == "markdown" and first.source.startswith("# "), path.name


@pytest.mark.notebook
@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs(path, monkeypatch, tmp_path):
    notebook = nbformat.read(path, as_version=4)
    assert all(not cell.get("outputs") for cell in notebook.cells if cell.cell_type == "code"), "commit it cleared"
    monkeypatch.setenv("CDPR_NOTEBOOK_FAST", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    NotebookClient(
        notebook, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    ).execute()
    errors = [o for c in notebook.cells for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors

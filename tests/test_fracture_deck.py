"""Damage and erosion from a keyword deck: *MAT_JOHNSON_COOK D1-D5 and *MAT_ADD_EROSION.

``fracture_bar.k`` is the self-stretched bar of ``test_fem_erosion`` as a deck (D1 = 0.04,
D2 = 0). ``fenics-sph info`` lists the damage as simulated and only the one criterion of its
*MAT_ADD_EROSION card that is not (MXEPS, a principal strain); ``fenics-sph run`` erodes the
cells whose plastic strain passed 0.04 and its glstat.csv balances, counting the eroded energy.
"""

from __future__ import annotations

import json
from pathlib import Path

from mpi4py import MPI

import numpy as np

from fenics_sph.cli import main
from fenics_sph.io.history import read_csv

DECK = Path(__file__).parent / "data" / "decks" / "fracture_bar.k"
RANK0 = MPI.COMM_WORLD.rank == 0


def test_info_lists_damage_as_simulated(capsys):
    assert main(["info", str(DECK)]) == 0
    out = capsys.readouterr().out
    if RANK0:
        head, _, notes = out.partition("notes:")
        assert "not simulated (1):" in head
        assert "MXEPS (maximum principal strain) is not simulated" in head
        assert "D1-D5" not in head and "never fails" not in out
        assert "damage D1-D5 with sigma* = mean stress / von Mises" in notes


def test_run_erodes_and_balances(tmp_path):
    out = MPI.COMM_WORLD.bcast(tmp_path, root=0) / "out"
    js = out.parent / "run.json"
    assert main(["run", str(DECK), "--out", str(out), "--no-progress", "--json", str(js)]) == 0
    if RANK0:
        g = read_csv(out / "glstat.csv")
        assert g["eroded_internal"][-1] > 0.05 * g["kinetic"][0]
        assert g["eroded_kinetic"][-1] == 0.0  # the nodes of deleted cells fly on, kept
        total = g["kinetic"] + g["internal"] + g["hourglass"] + g["eroded_internal"]
        np.testing.assert_allclose(g["total"], total, rtol=1e-12)
        assert np.max(np.abs(g["energy_ratio"] - 1.0)) < 0.01
        # without the eroded energy the balance would miss it
        assert np.min(total - g["eroded_internal"]) < 0.95 * total[0]
        assert json.loads(js.read_text())
        ms = read_csv(out / "matsum.csv")
        last = ms["t"] == ms["t"].max()
        assert ms["eroded_internal"][last][0] == g["eroded_internal"][-1]

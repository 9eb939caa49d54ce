"""The recipes in docs/recipes/ work when followed: their code runs and gives exact answers."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import numpy as np
import pytest

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _run_page(name: str) -> dict:
    """Execute the page's ```python blocks in order, in one namespace."""
    text = (DOCS / "recipes" / name).read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, f"{name}: no python block"
    ns: dict = {"__name__": f"recipe_{Path(name).stem}"}
    for block in blocks:
        exec(compile(block, str(DOCS / "recipes" / name), "exec"), ns)
    return ns


def test_add_a_part_type() -> None:
    """The recipe's spring part oscillates as cos(omega t) and keeps its energy in the driver."""
    ns = _run_page("add_a_part_type.md")
    springs, summary = ns["springs"], ns["summary"]
    omega = np.sqrt(springs.k / springs.m[0])
    t = summary.time
    assert abs(t - np.pi / 2.0) < 1e-12
    # central differences: the phase error is (omega dt)^2 / 24 a radian, dt = 0.05 x 2 / omega
    y = springs.x[:, 1] - springs.x0[:, 1]
    dt = 0.05 * springs.stable_dt()  # TSSFAC x the stable step (the last one is cut to t_end)
    tol = 0.01 * ((omega * dt) ** 2 / 24.0 * omega * t + 1e-12) + 0.01 * (omega * dt) ** 2
    np.testing.assert_allclose(y, 0.01 * np.cos(omega * t), atol=tol)
    assert np.all(springs.x[:, 0] == springs.x0[:, 0])  # nothing moves along x
    # the driver's energy: kinetic + spring energy stays the initial 2 x k (0.01)^2 / 2
    e0 = 2 * 0.5 * springs.k * 0.01**2
    hist = summary.history
    total = np.array(hist["kinetic"]) + np.array(hist["internal"])
    np.testing.assert_allclose(total, e0, rtol=(omega * dt) ** 2)
    assert max(hist["kinetic"]) > 0.9 * e0  # the energy did go through the kinetic part


def _module_blocks(name: str) -> list[tuple[str, str]]:
    """(module, code) of each ```python block whose first line is ``# fenics_sph.<module>``."""
    text = (DOCS / "recipes" / name).read_text(encoding="utf-8")
    out = []
    for block in re.findall(r"```python\n(.*?)```", text, flags=re.S):
        first, _, code = block.partition("\n")
        assert first.startswith("# fenics_sph."), f"{name}: block without its module: {first}"
        out.append((first[2:].strip(), code))
    return out


def test_add_a_keyword(monkeypatch: pytest.MonkeyPatch) -> None:
    """Each block applied in its module makes *DAMPING_GLOBAL read, checked and reported."""
    from fenics_sph.keyword import cards, model, parse_deck, reader
    from fenics_sph.keyword.errors import KeywordError

    # undone after the test: the class, the KEYWORDS entry, the checks, NOT_SIMULATED
    monkeypatch.setattr(model, "DampingGlobal", None, raising=False)
    monkeypatch.setitem(cards.KEYWORDS, "DAMPING_GLOBAL", None)
    monkeypatch.setattr(cards, "NOT_SIMULATED", cards.NOT_SIMULATED)
    checks = dict(reader._CHECKS)
    monkeypatch.setattr(reader, "_CHECKS", checks)
    for module, code in _module_blocks("add_a_keyword.md"):
        mod = importlib.import_module(module)
        exec(compile(code, f"add_a_keyword.md ({module})", "exec"), vars(mod))
    # a name imported into the reader is bound at import time: a real edit has it for free
    monkeypatch.setattr(reader, "NOT_SIMULATED", cards.NOT_SIMULATED)

    deck = parse_deck(
        "*KEYWORD\n*DAMPING_GLOBAL\n         0      0.05       0.0       0.5\n*END\n",
        source="d.k",
    )
    damping = deck.damping_global  # type: ignore[attr-defined]
    assert isinstance(damping, model.DampingGlobal)
    assert (damping.lcid, damping.valdmp, damping.stx, damping.sty) == (0, 0.05, 1.0, 0.5)
    assert damping.origin.line == 2
    assert "DAMPING_GLOBAL" in deck.not_simulated
    with pytest.raises(KeywordError, match=r"d\.k:3: \*DAMPING_GLOBAL: field VALDMP"):
        parse_deck("*KEYWORD\n*DAMPING_GLOBAL\n         0     -0.05\n*END\n", source="d.k")
    with pytest.raises(KeywordError, match=r"d\.k:3: \*DAMPING_GLOBAL: field STY"):
        parse_deck("*KEYWORD\n*DAMPING_GLOBAL\n0,0.05,1.0,-1.0\n*END\n", source="d.k")

"""docs/athlete.md's strength table is the code's (kickocp/models/anthropometry.py STRENGTH):
every joint direction's c, T0 at the reference athlete and ω_max, and the female values marked."""

from __future__ import annotations

from pathlib import Path

import pytest

from kickocp.models.anthropometry import STRENGTH, isometric_torque

DOC = Path(__file__).resolve().parents[1] / "docs" / "athlete.md"


def _table():
    text = DOC.read_text()
    start = text.index("<!-- strength-table:")
    end = text.index("<!-- /strength-table -->")
    lines = [line for line in text[start:end].splitlines() if line.startswith("| ")][2:]
    return {cells[0].replace(" ", "_"): cells[1:] for cells in ([c.strip() for c in line.strip("|").split("|")] for line in lines)}


def test_every_direction_is_in_the_doc_with_the_codes_numbers():
    table = _table()
    assert list(table) == list(STRENGTH)
    for name, (c_male, c_female, omega_max) in STRENGTH.items():
        cm, t_male, cf, t_female, w, source = table[name]
        assert float(cm) == c_male and float(cf.rstrip(" *")) == c_female and float(w) == omega_max
        assert float(t_male) == pytest.approx(isometric_torque(c_male, 70.0, 1.75), abs=0.05)
        assert float(t_female.rstrip(" *")) == pytest.approx(isometric_torque(c_female, 70.0, 1.75), abs=0.05)
        assert source
        if c_female != c_male:  # Anderson's female column: unverified, and marked so
            assert cf.endswith("*") and t_female.endswith("*")
    assert "female values of Anderson et al. 2007 are unverified" in DOC.read_text()

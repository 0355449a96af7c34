"""The report's tables fit a 1280 px page: wide CSV tables are split into parts that repeat
the label column, every cell of the CSV printed once, and Chromium lays the page out with
no element past the window's width."""

import csv
import json

import pytest
from browser import chromium, inspect

from footfe.report.html import MAX_COLUMNS, build_report, column_parts

CASES = ["barefoot", "flat_mat", "metatarsal_pad", "soft_plug", "total_contact", "flat_mat (base moments)"]


def _change_table(path, n_rows=12):
    """A Table 4.5-shaped CSV (variable, unit, base, location, then value / change / location
    per case) with long location words, as CaseComparison.rows() writes it."""
    head = ["variable", "unit", CASES[0], "location"]
    for n in CASES[1:]:
        head += [n, f"{n}: change %", f"{n}: location"]
    rows = [head]
    for i in range(n_rows):
        row = [f"max_principal_nominal_strain | plantar skin {i}", "MPa", f"{0.1234567 * (i + 1):.7f}",
               "middle of plantar skin, sub-hallux, 15 mm from MTH4"]
        for k, _ in enumerate(CASES[1:]):
            row += [f"{0.01 * (i + k + 1):.7f}", f"{-12.3456789 * (k + 1):.7f}", "top of fat pad, sub-MTH3"]
        rows.append(row)
    with open(path, "w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    return rows


def test_column_parts_keep_groups_and_the_label():
    head = ["variable", "unit", "base", "location"]
    for n in CASES[1:]:
        head += [n, f"{n}: change %", f"{n}: location"]
    parts = column_parts(head)
    assert all(p[0] == 0 and len(p) <= MAX_COLUMNS for p in parts)
    # every column but the label exactly once, in order
    assert [c for p in parts for c in p[1:]] == list(range(1, len(head)))
    # a case's value, change and location stay together
    for p in parts:
        names = [head[c] for c in p[1:]]
        for n in CASES[1:]:
            assert sum(x == n or x.startswith(n + ":") for x in names) in (0, 3)
    assert column_parts(["a", "b", "c"]) == [[0, 1, 2]]  # a narrow table is one part
    with pytest.raises(ValueError, match="at least 2 columns"):
        column_parts(head, max_columns=1)


def _section(tmp_path, rows_path):
    sec = {"key": "interventions", "title": "Barefoot vs interventions", "status": "done",
           "blocks": [{"kind": "table", "path": rows_path, "caption": "Table 4.5: every variable per case"}]}
    (tmp_path / "stages" / "interventions").mkdir(parents=True)
    (tmp_path / "stages" / "interventions" / "section.json").write_text(json.dumps(sec))


def test_a_wide_table_prints_every_cell_once(tmp_path):
    _section(tmp_path, "stages/interventions/t.csv")
    rows = _change_table(tmp_path / "stages" / "interventions" / "t.csv")
    html = build_report(tmp_path, ["interventions"], {"footfe version": "0"}).read_text()
    parts = column_parts(rows[0])
    assert len(parts) >= 3 and html.count("<table><caption>") == len(parts)
    # the label column once per part; every other header once
    assert html.count("<th>variable</th>") == len(parts)
    for name in rows[0][1:]:
        assert html.count(f"<th>{name}</th>") == 1
    assert html.count("top of fat pad, sub-MTH3") == 12 * (len(CASES) - 1)
    assert html.count("CSV</a>") == 1


def test_a_wide_table_fits_a_1280_px_page_in_chromium(tmp_path):
    if chromium() is None:
        pytest.skip("chromium is not installed (Debian: apt-get install -y chromium)")
    pytest.importorskip("websocket", reason="websocket-client is not installed (pip install websocket-client)")
    _section(tmp_path, "stages/interventions/t.csv")
    _change_table(tmp_path / "stages" / "interventions" / "t.csv")
    path = build_report(tmp_path, ["interventions"], {"footfe version": "0"})
    got = inspect(path, tmp_path / "page.png", width=1280, height=3000)
    assert got["exceptions"] == [] and got["failed"] == []
    assert got["view_width"] == 1280 and got["page_width"] <= 1280, got
    assert got["wide"] == [], got["wide"]

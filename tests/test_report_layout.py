"""The HTML reports on a 1400 px page: every table in a box that scrolls sideways, the
default tables of the sweep report and of compare no wider than the page's content, and
the meshsmooth version and the date under the title.

Widths are measured with matplotlib's metrics of DejaVu Sans (wider than the Helvetica and
Arial of the page's font list, so the estimate errs on the wide side): a table can be no
narrower than the sum over its columns of its widest unbreakable piece (a cell's longest
word: numbers never wrap; text is measured by words although its cells may also wrap
anywhere) plus the cell padding.
"""

from __future__ import annotations

import datetime as dt
import importlib.metadata
import re
from html.parser import HTMLParser

import numpy as np

from meshsmooth.methods import registry
from meshsmooth.study.protocol import variant_label
from meshsmooth.study.store import ResultStore
from meshsmooth.study.sweep_report import write_sweep_report
from meshsmooth.viz.report import CONTENT_WIDTH_PX, PAGE_WIDTH_PX, render_report

FONT_PX = 16 * 0.93  # the browser's 16 px default, and the tables' .93em
PADDING_PX = 2 * 0.8 * FONT_PX + 1  # .8em either side, and a border


class Tables(HTMLParser):
    """Every table's cells as (tag, classes, text), and the parents of each table."""

    def __init__(self):
        super().__init__()
        self.tables, self.parents, self.stack, self.cell = [], [], [], None
        self.generated, self._generated_at = None, None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "table":
            self.tables.append([])
            self.parents.append([(t, a.get("class")) for t, a in self.stack])
        if tag == "tr" and self.tables:
            self.tables[-1].append([])
        if tag in ("td", "th"):
            self.cell = [tag, (attrs.get("class") or "").split(), ""]
        if tag == "div" and attrs.get("class") == "generated":
            self.generated, self._generated_at = "", len(self.stack)
        self.stack.append((tag, attrs))

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self.cell is not None:
            self.tables[-1][-1].append(tuple(self.cell))
            self.cell = None
        while self.stack and self.stack.pop()[0] != tag:
            pass
        if self._generated_at is not None and len(self.stack) <= self._generated_at:
            self._generated_at = None  # the generated line is closed

    def handle_data(self, data):
        if self.cell is not None:
            self.cell[2] += data
        if self._generated_at is not None:
            self.generated += data


def parse(text: str) -> Tables:
    p = Tables()
    p.feed(text)
    return p


def text_width(text: str, *, bold: bool) -> float:
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import TextToPath

    prop = FontProperties(family="DejaVu Sans", weight="bold" if bold else "normal", size=100)
    return TextToPath().get_text_width_height_descent(text, prop, ismath=False)[0] * FONT_PX / 100


def min_table_width(rows) -> float:
    """The narrowest the table can be laid out: per column its widest unbreakable piece."""
    columns = max(len(r) for r in rows)
    widest = [0.0] * columns
    for r in rows:
        for j, (tag, _cls, text) in enumerate(r):
            words = text.split() or [""]
            widest[j] = max(widest[j], max(text_width(w, bold=tag == "th") for w in words))
    return sum(w + PADDING_PX for w in widest)


def test_the_width_measure_sees_a_table_too_wide():
    """The measure is not trivially small: 14 long unbreakable headers exceed the page."""
    html = render_report(title="t", sections=[{"heading": "h", "table": {
        "columns": [f"a_very_long_column_name_{k}" for k in range(14)], "rows": [[1.0] * 14]}}])
    assert min_table_width(parse(html).tables[0]) > CONTENT_WIDTH_PX


def test_every_table_scrolls_in_its_own_box_within_the_page():
    html = render_report(title="t", sections=[{"heading": "h", "table": {
        "columns": ["a", "b"], "rows": [[1, "x"]]}}, {"heading": "i", "table": {
        "columns": ["c"], "rows": [[2.5]]}}])
    css = re.search(r"<style>(.*)</style>", html, re.S)[1]
    rules = {k.strip(): v for k, v in re.findall(r"([^{}]+?)\s*\{([^}]*)\}", css)}
    assert "overflow-x: auto" in rules["div.table-wrap"]
    assert "max-width: 100%" in rules["div.table-wrap"]
    assert f"max-width: {CONTENT_WIDTH_PX}px" in rules["body"]
    assert "white-space: nowrap" in rules["td.num"]  # numbers never break
    assert "overflow-wrap: anywhere" in rules["td"]  # long names do
    assert CONTENT_WIDTH_PX <= PAGE_WIDTH_PX - 2 * 1.2 * 16  # with the body's padding
    p = parse(html)
    assert len(p.tables) == 2
    for parents in p.parents:  # each table directly inside a scrolling box
        assert parents[-1] == ("div", "table-wrap")


def _store(path, *, capped=()):
    """A store of every default method on two meshes, three seeds: a realistic width."""
    rng = np.random.default_rng(0)
    labels = [variant_label(*v) for v in registry.default_variants()]
    with ResultStore(path) as store:
        for mesh in ("meshes/fandisk.obj", "cad-part"):
            for seed in range(3):
                for label in labels:
                    store.put({"task_key": f"{mesh}/{seed}/{label}", "status": "done",
                               "mesh": mesh, "sigma": 0.3, "seed": seed, "label": label,
                               "method": label.split()[0], "E_v_0": 0.05, "E_n_0": 0.6,
                               "E_v_at_tau": float(rng.uniform(0.001, 0.02)),
                               "E_n_at_tau": float(rng.uniform(0.05, 0.4)),
                               "E_n_at_auto": float(rng.uniform(0.05, 0.4)),
                               "tau": float(rng.uniform(1, 300)), "iterations": 300,
                               "max_iterations": 300,
                               "minimum_reached": 0 if (mesh, seed, label) in capped else 1})
    return labels


def test_the_sweep_report_tables_fit_the_page(tmp_path):
    _store(tmp_path / "s.sqlite", capped={("cad-part", 1, "mcf (cotangent)")})
    result = write_sweep_report(tmp_path / "s.sqlite", tmp_path / "out")
    p = parse(result["paths"]["html"].read_text(encoding="utf-8"))
    assert len(p.tables) >= 4  # best, all methods, capped runs, automatic stop
    widths = [min_table_width(t) for t in p.tables]
    assert max(widths) <= CONTENT_WIDTH_PX, widths


def test_the_compare_table_fits_the_page():
    from meshsmooth.study.report import TABLE_COLUMNS

    labels = [variant_label(*v) + " ★ best weights" for v in registry.default_variants()]
    html = render_report(title="t", sections=[{"heading": "h", "table": {
        "columns": TABLE_COLUMNS,
        "rows": [[lbl] + [0.012345678] * (len(TABLE_COLUMNS) - 1) for lbl in labels]}}])
    assert min_table_width(parse(html).tables[0]) <= CONTENT_WIDTH_PX


def test_the_page_shows_the_version_and_the_date():
    when = dt.datetime(2026, 3, 4, 5, 6, tzinfo=dt.timezone.utc)
    p = parse(render_report(title="t", sections=[{"heading": "h", "text": "x"}], generated=when))
    version = importlib.metadata.version("meshsmooth")
    assert " ".join(p.generated.split()) == f"made by meshsmooth {version} on 2026-03-04 05:06 UTC"


def test_a_written_report_is_dated_today(tmp_path):
    _store(tmp_path / "s.sqlite")
    before = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d")
    html = write_sweep_report(tmp_path / "s.sqlite", tmp_path / "out")["paths"]["html"]
    after = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d")
    generated = parse(html.read_text(encoding="utf-8")).generated
    assert importlib.metadata.version("meshsmooth") in generated
    assert re.search(r"on (\d{4}-\d\d-\d\d) \d\d:\d\d UTC", generated)[1] in (before, after)

import re

import pytest


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    from agents.reproduce import reproduce

    out = tmp_path_factory.mktemp("repro")
    page = reproduce(out, grid="quick", horizon_s=60, progress=False, log=lambda s: None)
    return out, page.read_text()


def test_every_figure_of_the_report_exists(report):
    out, text = report
    sources = re.findall(r'<img src="([^"]+)"', text)
    assert len(sources) >= 20
    for number in range(13, 25):  # the counterparts of the paper's Figs. 13-24
        assert any(f"/fig{number}_" in src or src.startswith(f"fig{number}_") for src in sources), (
            number
        )
    for src in sources:
        assert (out / src).is_file(), src
        assert (out / src).stat().st_size > 5000, src


def test_every_table_is_complete(report):
    _, text = report
    tables = re.findall(r"<table.*?</table>", text, flags=re.S)
    assert len(tables) >= 6
    for table in tables:
        rows = re.findall(r"<tr.*?</tr>", table, flags=re.S)[1:]  # below the header
        assert rows, table[:200]
        width = None
        for row in rows:
            cells = [c.strip() for c in re.findall(r"<td.*?>(.*?)</td>", row, flags=re.S)]
            assert cells and all(c and c.lower() not in ("nan", "none") for c in cells), row
            width = width or len(cells)
            assert len(cells) == width
    for heading in ("vehicle", "missions", "Dynamic Programming", "findings", "Table 3"):
        assert heading in text


def test_rerun_skips_what_is_up_to_date(report):
    from agents.reproduce import reproduce

    out, _ = report
    said = []
    reproduce(out, grid="quick", horizon_s=60, progress=False, log=said.append)
    assert any("maps: up to date" in s for s in said)
    assert sum("up to date" in s for s in said) >= 10

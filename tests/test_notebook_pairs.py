"""Every chapter is a jupytext pair; the text file (py:percent) is the source of truth.

If this fails, regenerate the notebook from its source:  jupytext --sync book/NN_name.py
"""
from pathlib import Path

import jupytext
import nbformat
import pytest

BOOK = Path(__file__).resolve().parents[1] / "book"
SOURCES = sorted(BOOK.glob("[0-9][0-9]_*.py"))


def cells_of(notebook) -> list[tuple[str, str]]:
    return [(cell.cell_type, cell.source.strip()) for cell in notebook.cells]


def pair_differences(source: Path, notebook: Path) -> list[str]:
    """Describe where the .py source and the .ipynb disagree (empty when in sync)."""
    if not notebook.exists():
        return [f"{notebook.name} is missing"]
    want = cells_of(jupytext.read(source))
    have = cells_of(nbformat.read(notebook, as_version=4))
    problems = []
    if len(want) != len(have):
        problems.append(f"{source.name} has {len(want)} cells, {notebook.name} has {len(have)}")
    for i, (w, h) in enumerate(zip(want, have)):
        if w != h:
            problems.append(f"cell {i} differs: {w[1][:60]!r} vs {h[1][:60]!r}")
            break
    return problems


def test_book_has_chapters():
    assert SOURCES, "no chapter sources found in book/"


@pytest.mark.parametrize("source", SOURCES, ids=lambda p: p.stem)
def test_notebook_matches_its_text_source(source):
    problems = pair_differences(source, source.with_suffix(".ipynb"))
    assert not problems, f"{source.name} and its notebook are out of sync (run jupytext --sync): {problems}"


@pytest.mark.parametrize("notebook", sorted(BOOK.glob("[0-9][0-9]_*.ipynb")), ids=lambda p: p.stem)
def test_every_notebook_has_a_text_source(notebook):
    assert notebook.with_suffix(".py").exists()


@pytest.mark.parametrize("side", ["source", "notebook"])
def test_an_edit_to_one_side_is_detected(tmp_path, side):
    source = SOURCES[0]
    src, nb = tmp_path / source.name, tmp_path / source.with_suffix(".ipynb").name
    src.write_text(source.read_text())
    nb.write_text(source.with_suffix(".ipynb").read_text())
    assert pair_differences(src, nb) == []
    if side == "source":
        src.write_text(src.read_text().replace("# # Chapter", "# # Edited chapter", 1))
    else:
        notebook = nbformat.read(nb, as_version=4)
        notebook.cells[1].source += "\nprint('edited only in the notebook')"
        nbformat.write(notebook, nb)
    assert pair_differences(src, nb) != []

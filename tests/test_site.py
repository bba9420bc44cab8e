"""The book as a website (softac/book.py, site/): built in quick mode, then read in headless Chromium.

The build needs the [book] extra (pip install -e ".[book]") and the browser check Debian's chromium
(apt-get install -y chromium); without them those tests are skipped, saying which is missing. The quick build
goes to build/book/quick, where `softac book build --quick` puts it, so a second run is served from its cache.
"""
from __future__ import annotations

import fcntl
import importlib.util
import re
import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np
import pytest

from softac.lab import site as book

REPO = Path(__file__).resolve().parent.parent
OUT = REPO / "build" / "book"


def _load_check():
    spec = importlib.util.spec_from_file_location("site_check", REPO / "site" / "check.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["site_check"] = module  # dataclasses look their module up by name
    spec.loader.exec_module(module)
    return module


check = _load_check()
MISSING_EXTRA = [m for m in ("sphinx", "myst_nb", "sphinx_book_theme", "mathjax", "jupytext", "websockets")
                 if importlib.util.find_spec(m) is None]
CHROMIUM = check.find_chromium()
needs_book = pytest.mark.skipif(bool(MISSING_EXTRA), reason=f"the [book] extra is not installed "
                                f"({', '.join(MISSING_EXTRA)} missing): pip install -e \".[book]\"")
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="no chromium on PATH: apt-get install -y chromium")
# Under pytest-xdist (`-n auto`, the default) every site test goes to one worker, which builds the site once.
pytestmark = pytest.mark.xdist_group("site")


@pytest.fixture(scope="module")
def quick_site():
    """The quick-mode build (one build at a time: two pytest-xdist workers share the folder)."""
    OUT.mkdir(parents=True, exist_ok=True)
    digest = book.inputs_digest()  # fixed for this module: a package edit meanwhile must not re-execute chapters
    with open(OUT / "quick.lock", "w") as lock, pytest.MonkeyPatch.context() as patch:
        fcntl.flock(lock, fcntl.LOCK_EX)
        patch.setattr(book, "inputs_digest", lambda: digest)
        html = book.build("quick", OUT, quiet=True)
        yield html
        fcntl.flock(lock, fcntl.LOCK_UN)


def _text(html_file: Path) -> str:
    return re.sub(r"<[^>]+>", "", html_file.read_text())


@pytest.mark.site
@needs_book
def test_landing_page_is_the_readmes_front_matter_linking_every_chapter_and_exercise_set(quick_site):
    readme = (REPO / "README.md").read_text()
    opening = readme.split("\n\n")[1].split()[:12]  # the first paragraph after the title
    index = quick_site / "index.html"
    assert " ".join(opening) in " ".join(_text(index).split())
    links = set(re.findall(r'href="([^"#]+)"', index.read_text()))
    assert {f"chapters/{c.stem}.html" for c in book.chapter_sources()} <= links
    assert {f"exercises/{e.stem}.html" for e in book.exercise_sources()} <= links
    assert not any(".ipynb" in link for link in links)  # the README's notebook links now point at the pages


@pytest.mark.site
@needs_book
def test_the_findings_page_lists_every_declared_comparison_with_its_state_and_chapter(quick_site):
    from softac.lab.runs import load_plan
    from softac.lab.stats import read_hypothesis

    plan = load_plan()
    page = quick_site / "findings.html"
    text = " ".join(_text(page).split()).translate(str.maketrans({"\u2019": "'", "\u201c": '"', "\u201d": '"'}))
    for name in plan.hypotheses:
        reading = read_hypothesis(plan, name)
        state = "pending" if not reading.complete else "decided" if reading.decided else "not decided"
        scores = f"{reading.seeds_in[0]} v {reading.seeds_in[1]} of {reading.seeds_declared} {state}"
        assert f"{name} " in text and scores in text, name
        if plan.hypotheses[name].note:  # what was declared with it, pooled runs committed before it included
            assert " ".join(plan.hypotheses[name].note.split())[:40] in text, name
    links = set(re.findall(r'href="([^"#]+)"', page.read_text()))
    assert {f"chapters/{c.stem}.html" for c in book.chapter_sources()
            if int(c.stem[:2]) in {h.chapter for h in plan.hypotheses.values()}} <= links
    assert 'href="findings.html"' in (quick_site / "index.html").read_text()


def _outside_fences(lines):
    """The lines outside fenced code blocks (an algorithm box's "eq. (tag)" is code, not a link)."""
    inside = False
    for line in lines:
        if line.lstrip("# ").startswith("```"):
            inside = not inside
        elif not inside:
            yield line


@pytest.mark.site
@needs_book
def test_every_tagged_equation_has_an_anchor_and_prose_references_link_to_it(quick_site):
    tags = {c.stem: set(re.findall(r"\\tag\{([^{}]+)\}", c.read_text())) for c in book.chapter_sources()}
    everywhere = set().union(*tags.values())
    for source in book.chapter_sources():
        page = (quick_site / "chapters" / f"{source.stem}.html").read_text()
        for tag in tags[source.stem]:
            assert f'id="eq-{tag}"' in page, (source.stem, tag)
        prose = "\n".join(line for line in _outside_fences(source.read_text().splitlines())
                          if line.startswith("# ") and "`" not in line)
        cited = {t for t in re.findall(r"\(([a-z0-9]+(?:-[a-z0-9]+)+)\)", prose) if t in everywhere}
        linked = set(re.findall(r'<a class="eqref reference internal" href="[^"]*#eq-([^"]+)"', page))
        assert cited <= linked, (source.stem, cited - linked)
    assert any(tags.values()), "no chapter has a tagged equation: the check above checked nothing"


@pytest.mark.site
@needs_book
def test_a_prose_edit_renders_from_the_cache_and_a_code_edit_executes(quick_site, monkeypatch, capfd):
    original = book.staged_chapter
    target = "02_tabular_soft_policy_iteration"  # the quickest chapter to execute

    def edited(addition):
        def staged(text, mode, digest):
            staged_text = original(text, mode, digest)
            return staged_text + addition if "Chapter 2." in text else staged_text
        return staged

    monkeypatch.setattr(book, "staged_chapter", edited("\n# %% [markdown]\n# An added sentence, zebra-7.\n"))
    book.build("quick", OUT)
    log = capfd.readouterr()
    assert "zebra-7" in (quick_site / "chapters" / f"{target}.html").read_text()
    assert "Executing notebook" not in log.out + log.err and "Using cached notebook" in log.out + log.err

    new_code = f"print('an added cell, zebra-8', {uuid.uuid4().hex!r})"  # new to the cache, even the build folder's
    monkeypatch.setattr(book, "staged_chapter", edited(f"\n# %%\n{new_code}\n"))
    book.build("quick", OUT)
    log = capfd.readouterr()
    assert "zebra-8" in (quick_site / "chapters" / f"{target}.html").read_text()
    assert f"{target}.py: Executing notebook" in log.out + log.err

    monkeypatch.setattr(book, "staged_chapter", original)
    book.build("quick", OUT, quiet=True)  # leave the build as the sources say


@pytest.mark.site
@needs_book
@needs_chromium
def test_every_page_passes_the_browser_check(quick_site):
    screenshots = quick_site.parent / "screenshots"
    reports = check.check_site(quick_site, CHROMIUM, screenshots, log=lambda line: None)
    pages = {r.page for r in reports}
    assert {f"chapters/{c.stem}.html" for c in book.chapter_sources()} <= pages
    assert {f"exercises/{e.stem}.html" for e in book.exercise_sources()} | {"index.html"} <= pages
    failed = [check.format_report(r) for r in reports if not r.ok]
    assert not failed, "\n".join(failed)
    for report in reports:
        if report.page.startswith("chapters/"):  # every chapter has equations, figures and code: the checks saw them
            assert report.counts["math"] > 0 and report.counts["images"] > 0 and report.counts["sections"] > 0
            assert report.counts["code cells"] > 0 and 0 < report.weight_first_view <= report.weight
        name = report.page.removesuffix(".html").replace("/", "__")
        for shot in (screenshots / f"{name}.png", screenshots / f"{name}-390.png"):
            assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (screenshots / "chapters__01_maximum_entropy_rl-390-eq1.png").exists()  # the first equation, on a phone


@pytest.mark.site
@needs_book
@needs_chromium
def test_an_author_learns_which_displays_must_be_broken_without_a_rebuild(quick_site, tmp_path):
    tool = [sys.executable, str(REPO / "site" / "display_widths.py"), "--site", str(quick_site)]
    fits = subprocess.run(tool + [str(REPO / "book" / "01_maximum_entropy_rl.py")], capture_output=True, text=True)
    assert fits.returncode == 0 and fits.stdout.strip().endswith("0 display(s) must be broken"), fits.stdout
    wide = tmp_path / "13_wide.py"  # one display over twice a phone's column, one a little over it, one that fits
    wide.write_text("# %% [markdown]\n# $$ " + " + ".join(f"x_{{{i}}}" for i in range(1, 15)) + " \\tag{too-wide} $$\n"
                    "#\n# $$ " + " + ".join(f"y_{{{i}}}" for i in range(1, 8)) + " \\tag{a-little-wide} $$\n"
                    "#\n# $$ z = 1 \\tag{fits} $$\n")
    found = subprocess.run(tool + [str(wide)], capture_output=True, text=True)
    assert found.returncode == 1 and found.stdout.strip().endswith("1 display(s) must be broken"), found.stdout
    assert re.search(r"390 px\s+13 too-wide .*MUST BREAK", found.stdout)
    assert re.search(r"390 px\s+13 a-little-wide .*shrinks to fit", found.stdout)
    assert "fits" not in found.stdout.replace("shrinks to fit", "")


def _notebook_cells(notebook, kind="code"):
    return [cell.source for cell in notebook.cells if cell.cell_type == kind]


@pytest.mark.site
@needs_book
def test_each_chapter_page_offers_its_executed_notebook_its_source_and_its_exercises(quick_site):
    import jupytext
    import nbformat

    for source in book.chapter_sources():
        page = (quick_site / "chapters" / f"{source.stem}.html").read_text()
        assert f'href="../notebooks/{source.stem}.ipynb"' in page and f'href="../notebooks/{source.stem}.py"' in page
        assert "_sources/" not in page  # the staged source (with its os.chdir) is not offered
        assert (quick_site / "notebooks" / f"{source.stem}.py").read_text() == source.read_text()
        raw = (quick_site / "notebooks" / f"{source.stem}.ipynb").read_text()
        assert book.SETUP_MARK not in raw and "os.chdir(" not in raw and str(REPO) not in raw
        notebook = nbformat.reads(raw, as_version=4)
        assert _notebook_cells(notebook) == _notebook_cells(jupytext.reads(source.read_text(), fmt="py:percent"))
        assert any(cell.get("outputs") for cell in notebook.cells if cell.cell_type == "code")
        number = source.stem[:2]
        for exercise in [e for e in book.exercise_sources() if e.stem.startswith(f"ch{number}_")]:
            assert f'href="../exercises/{exercise.stem}.py"' in page
            assert f'href="../exercises/{exercise.stem}.html"' in page
            assert f"softac grade ch{number}" in _text(quick_site / "chapters" / f"{source.stem}.html")
            assert (quick_site / "exercises" / f"{exercise.stem}.py").read_text() == exercise.read_text()


@pytest.mark.site
@needs_book
def test_the_library_source_a_chapter_shows_is_highlighted_python(quick_site):
    page = (quick_site / "chapters" / "01_maximum_entropy_rl.html").read_text()
    blocks = re.findall(r'<div class="highlight-python notranslate"><div class="highlight"><pre>(.*?)</pre>', page, re.S)
    shown = [b for b in blocks if "softmax_policy" in re.sub(r"<[^>]+>", "", b)]
    assert shown and '<span class="k">def</span>' in shown[0]  # Pygments' tokens, not grey text
    assert "copybutton.js" in page


@pytest.mark.site
@needs_book
def test_figures_and_equations_are_numbered_with_their_names_kept_as_anchors(quick_site):
    assert not (quick_site / "genindex.html").exists()  # no empty index page
    for source in book.chapter_sources():
        text, chapter = source.read_text(), int(source.stem[:2])
        page = (quick_site / "chapters" / f"{source.stem}.html").read_text()
        captions = re.findall(r"^# \*\*Figure (\d+)\.(\d+)\.\*\*", text, re.M)
        assert captions, f"{source.stem} captions no figure: a '**Figure {chapter}.k.**' line under each"
        for n, k in captions:
            assert int(n) == chapter, (source.stem, n, k)  # a chapter numbers its own figures
            assert re.search(rf'<p class="softac-caption" id="fig-{n}-{k}">', page), (source.stem, n, k)
        tags = list(dict.fromkeys(re.findall(r"\\tag\{([^{}]+)\}", text)))
        numbers = {tag: f"{chapter}.{i + 1}" for i, tag in enumerate(tags)}
        for tag, number in numbers.items():
            assert f"\\tag{{{number}}}" in page and f"\\tag{{{tag}}}" not in page, (source.stem, tag)
        for tag, shown in re.findall(r'<a class="eqref reference internal" href="#eq-([^"]+)" title="[^"]+">([^<]+)</a>',
                                     page):
            assert shown == numbers[tag], (source.stem, tag, shown)


@pytest.mark.site
@needs_book
def test_pages_carry_only_the_icons_they_use_and_no_embedded_images(quick_site):
    icons = quick_site / "_static" / "scripts" / "fontawesome.js"
    assert icons.stat().st_size < 200_000  # the theme's copy: 1.56 MB (the browser check sees every icon drawn)
    for page in (quick_site / "chapters").glob("*.html"):
        article = page.read_text().split("<article", 1)[1]
        assert 'src="data:image' not in article, page.name


BROKEN_PAGE = r"""<!DOCTYPE html><html><head><title>broken</title>
<script>MathJax = {tex: {inlineMath: [['\\(', '\\)']], displayMath: [['\\[', '\\]']]}};</script><script src="mathjax/tex-chtml.js"></script>
<script src="softac.js"></script>
</head><body>
<div class="bd-sidebar-primary"><nav><a href="index.html">Home</a></nav></div>
<article><h1>Broken</h1>
<section id="listed"><h2>Listed</h2><p>A section the page's contents lists.</p></section>
<section id="unlisted"><h2>Unlisted</h2>
<p>Raw display math: $$ x^2 \tag{raw} $$</p>
<p><span class="math">\(\left( x \)</span></p>
<div class="math" id="eq-clipped" style="width: 200px; display: flex; justify-content: flex-end; overflow: hidden">
\[ a_1 + a_2 + a_3 + a_4 + a_5 + a_6 + a_7 + a_8 + a_9 + a_{10} \tag{clipped} \]</div>
<div class="math" id="eq-scrolls" style="width: 200px; overflow-x: auto">
\[ b_1 + b_2 + b_3 + b_4 + b_5 + b_6 + b_7 + b_8 + b_9 + b_{10} \tag{scrolls} \]</div>
<div class="math" id="eq-hidden" style="width: 200px; overflow: hidden">
\[ c_1 + c_2 + c_3 + c_4 + c_5 + c_6 + c_7 + c_8 + c_9 + c_{10} \tag{hidden} \]</div>
<div class="math" id="eq-phone" style="overflow: hidden">
\[ d_1 + d_2 + d_3 + d_4 + d_5 + d_6 + d_7 + d_8 + d_9 + d_{10} + d_{11} + d_{12} + d_{13} + d_{14} + d_{15} + d_{16}
    + d_{17} + d_{18} + d_{19} + d_{20} \]</div>
<div class="math" id="eq-shrinks" style="width: 174px; overflow-x: auto; overflow-y: hidden"><!-- its display is 183 px at 16 px: 1.05 times its box -->
\[ e_1 + e_2 + e_3 + e_4 + e_5 + e_6 \]</div>
<pre id="pre-hidden" style="width: 200px; overflow: hidden">x = "a code line far wider than the two hundred pixels of its box"</pre>
<pre id="pre-nobar" style="width: 200px; overflow-x: auto; scrollbar-width: none">y = "a code line far wider than its box, scrolling unseen"</pre>
<pre id="pre-scrolls" style="width: 200px; overflow-x: auto">z = "a code line far wider than its box, with its scrollbar"</pre>
<div class="cell_input" id="cell-no-copy"><pre>w = 1</pre></div>
<p id="long-name">See <code>softac.a_name_far_too_long_to_fit_a_phone_screen_on_one_line_with_no_place_to_break</code>.</p>
<img src="missing.png" alt="missing">
<a href="nowhere.html">dead</a> <a href="index.html#no-such-id">bad fragment</a> <a href="index.html#here">good</a>
</section></article>
<nav class="bd-toc-nav"><a href="#listed">Listed</a></nav>
<script>console.error("an error for the console check"); notAFunction();</script>
</body></html>"""


@needs_chromium
def test_the_browser_check_reports_each_kind_of_fault(tmp_path):
    if importlib.util.find_spec("mathjax") is None or importlib.util.find_spec("websockets") is None:
        pytest.skip("the [book] extra is not installed (mathjax, websockets): pip install -e \".[book]\"")
    import mathjax

    es5 = Path(mathjax.__file__).parent / "static" / "mathjax" / "es5"
    (tmp_path / "mathjax").mkdir()
    (tmp_path / "mathjax" / "tex-chtml.js").write_bytes((es5 / "tex-chtml.js").read_bytes())
    (tmp_path / "softac.js").write_bytes((REPO / "site" / "_static" / "softac.js").read_bytes())
    (tmp_path / "index.html").write_text('<html><body><p id="here">fine</p></body></html>')
    (tmp_path / "broken.html").write_text(BROKEN_PAGE)
    [report] = check.check_site(tmp_path, CHROMIUM, pages=["broken.html"], log=lambda line: None)
    problems = report.problems
    assert any("an error for the console check" in p for p in problems["console"])
    assert any("notAFunction" in p for p in problems["console"])
    assert any("MathJax error" in p for p in problems["math"])
    assert any("$$" in p for p in problems["math"])
    # wider than its column: a start pushed out of reach, an end hidden, a scroll with no scrollbar are faults; a
    # code line's scroll with its scrollbar is not, a display's is (it is read in parts), unless the site's rule
    # (softac.js) shrinks it to fit; at a phone's width more is too wide (the check loads the page at both)
    laptop, phone = problems["fit at 1366 px"], problems["fit at 390 px"]
    assert any("cut off on the left" in p and "#eq-clipped" in p for p in laptop)
    assert any("cut off on the right" in p and "#eq-hidden" in p for p in laptop)
    assert any(p.startswith("code line #pre-hidden cut off on the right") for p in laptop)
    assert any("#pre-nobar" in p and "no visible scrollbar" in p for p in laptop)
    assert not any("#pre-scrolls" in p for p in laptop + phone)
    assert any(p.startswith("display #eq-scrolls scrolls") for p in laptop)
    assert not any("#eq-shrinks" in p for p in laptop + phone)
    assert any("#eq-phone" in p for p in phone) and not any("#eq-phone" in p for p in laptop)
    assert any(p.startswith("inline code #long-name runs past the right edge of the screen") for p in phone)
    assert any("page is" in p and "wider than the screen" in p for p in phone)
    assert not any("#long-name" in p or "wider than the screen" in p for p in laptop)
    assert any("#cell-no-copy" in p and "copy button" in p for p in problems["code"])
    assert any("missing.png" in p for p in problems["images"])
    assert any(p.startswith("nowhere.html: HTTP 404") for p in problems["links"])
    assert any("no-such-id" in p for p in problems["links"])
    assert not any("#here" in p for p in problems["links"])
    assert [p for p in problems["toc"] if "Unlisted" in p] and not [p for p in problems["toc"] if "'Listed'" in p]
    assert any("not in the book's table of contents" in p for p in problems["toc"])


@needs_book  # the site's extension imports docutils, which the [book] extra installs
def test_a_readers_notebook_has_no_setup_cell_and_no_build_path(tmp_path):
    import nbformat

    sys.path.insert(0, str(REPO / "site" / "_ext"))
    try:
        import softac_pages
    finally:
        sys.path.remove(str(REPO / "site" / "_ext"))
    repo = tmp_path / "repo"
    staged = book.staged_chapter("# %%\nprint('hello')\n", "quick", "0")
    setup_source = staged.split("# %%")[1].split("\n", 1)[1]
    notebook = nbformat.v4.new_notebook(cells=[
        nbformat.v4.new_code_cell(setup_source),
        nbformat.v4.new_code_cell("print(path)", outputs=[nbformat.v4.new_output(
            "stream", name="stdout", text=f"wrote {repo}/book/results/x.csv and {repo}/README.md\n")])])
    reader = softac_pages.reader_notebook(notebook, repo)
    assert len(reader.cells) == 1 and reader.cells[0].source == "print(path)"
    assert reader.cells[0].outputs[0]["text"] == "wrote results/x.csv and README.md\n"
    assert str(repo) not in nbformat.writes(reader)


def test_policy_animation_is_a_looping_gif_at_the_robots_own_speed(tmp_path):
    import imageio.v3 as iio

    from softac.envs import make_env
    from softac.sac import SAC, SACConfig

    env_id = "HalfCheetah-v5"  # dt = 0.05 s: at 10 frames a second a frame every 2 steps, 5 frames in 0.5 s
    dt = make_env(env_id).unwrapped.dt
    agent = SAC.for_env(make_env(env_id), SACConfig(hidden=(16, 16), buffer_size=100, batch_size=32))
    path = book.policy_animation(agent, env_id, tmp_path / "cheetah.gif", seconds=0.5, fps=10, size=(64, 96))
    frames = iio.imread(path, index=None)
    meta = iio.immeta(path)
    assert frames.shape == (round(0.5 * 10), 64, 96, 3)  # HalfCheetah never terminates: no frame missing
    assert meta["loop"] == 0
    assert meta["duration"] == pytest.approx(1000 * round(1 / (10 * dt)) * dt, abs=5)  # GIF: whole 10 ms
    assert not np.array_equal(frames[0], frames[-1])
    with pytest.raises(ValueError, match="fps"):
        book.policy_animation(agent, env_id, tmp_path / "fast.gif", fps=100)


def test_policy_animation_keeps_a_models_own_tracking_camera(tmp_path):
    import imageio.v3 as iio

    from softac.envs import make_env
    from softac.sac import SAC, SACConfig

    # the biped's model has a named trackcom camera; replacing it by a body-tracking free camera at the default
    # distance filmed the floor beside the small robot (about 1 blue pixel a frame instead of ~2,000 of its torso)
    agent = SAC.for_env(make_env("softac/Biped-v0"), SACConfig(hidden=(16, 16), buffer_size=100, batch_size=32))
    frames = iio.imread(book.policy_animation(agent, "softac/Biped-v0", tmp_path / "biped.gif", seconds=0.5,
                                              fps=10), index=None).astype(int)
    torso_blue = (frames[..., 2] > frames[..., 0] + 60) & (frames[..., 2] > frames[..., 1] + 20)
    assert torso_blue.sum(axis=(1, 2)).min() > 500  # the blue torso is in every frame


def test_checking_a_site_that_was_not_built_is_a_one_line_error(tmp_path):
    done = subprocess.run([sys.executable, "-m", "softac", "book", "check", "--quick", "--out", str(tmp_path)],
                          capture_output=True, text=True)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"softac: error: no built site at {tmp_path / 'quick' / 'html'}: run softac book build --quick first"]


def test_checking_pages_left_by_a_failed_build_is_a_one_line_error(tmp_path):
    html = tmp_path / "quick" / "html"  # what a build that failed leaves: the previous pages, no built.json
    html.mkdir(parents=True)
    (html / "index.html").write_text("<html><body>an older build</body></html>")
    done = subprocess.run([sys.executable, "-m", "softac", "book", "check", "--quick", "--out", str(tmp_path)],
                          capture_output=True, text=True)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"softac: error: the last build into {tmp_path / 'quick'} did not finish (no built.json), so its pages may "
        "not be the sources': run softac book build --quick again"]


def test_the_sites_progress_bar_prints_only_its_last_state(monkeypatch, capsys):
    import tqdm.auto

    monkeypatch.setattr(tqdm.auto, "tqdm", tqdm.auto.tqdm)  # restored after the test
    book.use_last_state_progress_bars()
    bar = tqdm.auto.tqdm(range(7), desc="steps", mininterval=0)
    for _ in bar:
        bar.set_postfix(loss=1.0)  # each set_postfix redraws a normal bar
    bar.close()
    assert tqdm.auto.tqdm(range(3), disable=True) is not None
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and "7/7" in lines[0] and "loss=1" in lines[0]

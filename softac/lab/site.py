"""The book as a website, and the policy animations the robot chapter embeds.

``softac book build`` stages a Sphinx source folder under ``build/book/<mode>/src`` (the landing page from the
README's front matter, one page per chapter from its jupytext source, one page per exercise set) and renders it
into ``build/book/<mode>/html`` with ``site/conf.py`` (Sphinx, MyST-NB, sphinx-book-theme; the ``[book]`` extra).
Full mode, the default, executes every chapter as a reader's Jupyter would; ``--quick`` sets ``SOFTAC_QUICK=1``
(seconds a chapter, for CI). Each mode keeps its own jupyter-cache, keyed on a chapter's code cells and on a
digest of the package's source and the committed results: a prose edit re-renders from the cache, a code change
re-executes. A chapter that fails to execute is named in one line (its file, the line and cell that raised, the
error) and stops the build; ``--keep-going`` builds the rest, the failure shown on that chapter's page
(``site/_ext/softac_failures.py``), and still fails. ``softac book check`` opens every built page in headless
Chromium (``site/check.py``).
"""
from __future__ import annotations

import base64
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]  # softac/lab/site.py -> the repository
SITE = REPO / "site"
BOOK = REPO / "book"
README = REPO / "README.md"
EXERCISES = REPO / "exercises"
DEFAULT_OUT = REPO / "build" / "book"
MODES = ("full", "quick")
# Written beside a mode's html/ when a build finishes, removed when one starts: the check refuses a site without it
# (a failed build leaves the last good pages in place, which would otherwise pass for the current sources).
BUILT = "built.json"
# Written beside html/ by site/_ext/softac_failures.py: the chapters that failed to execute in the last build.
FAILURES = "failures.json"
# The README sections shown on the landing page, in this order, after its title and opening paragraphs.
LANDING_SECTIONS = ("The chapters", "Exercises", "Quick start")
FINDINGS = "findings"  # the page of the plan's declared comparisons (softac.lab.findings), if the book has a plan


class BookError(Exception):
    """The book cannot be built or checked as asked (a missing tool or folder); the message says what to do."""


def chapter_sources() -> list[Path]:
    return sorted(BOOK.glob("[0-9][0-9]_*.py"))


def exercise_sources() -> list[Path]:
    return sorted(EXERCISES.glob("ch[0-9][0-9]_*.py"))


# --- reading a chapter -----------------------------------------------------------------------------------------

def inputs_digest() -> str:
    """A digest of what a chapter's outputs depend on besides its own code: the package and the committed results.

    The package is read as it is on disk (an edit re-executes the chapters); the results as committed
    (``git rev-parse HEAD:book/results``), since the run queue rewrites their files every few minutes while it
    trains and the book publishes committed results. This module is left out: it builds the site, and a change
    to it should not re-execute every chapter (``--rerun`` after changing ``policy_animation``)."""
    digest = hashlib.sha256()
    for path in sorted((REPO / "softac").rglob("*.py")):
        if path != Path(__file__).resolve():
            digest.update(str(path.relative_to(REPO)).encode() + b"\0" + path.read_bytes() + b"\0")
    committed = subprocess.run(["git", "rev-parse", "HEAD:book/results", "HEAD:book/runs.toml"], cwd=REPO,
                               capture_output=True, text=True)
    if committed.returncode == 0:
        digest.update(committed.stdout.encode())
    else:  # not a git clone: the files as they are
        for path in [*sorted((BOOK / "results").rglob("*")), BOOK / "runs.toml"]:
            if path.is_file():
                digest.update(str(path.relative_to(REPO)).encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def staged_chapter(text: str, mode: str, digest: str) -> str:
    """A chapter's py:percent source with a hidden first cell that runs it where `jupyter execute
    book/NN_*.ipynb` would (book/, where it finds results/ and writes runs/), in this build's mode, with
    progress bars a page can show (``use_last_state_progress_bars``).

    The cell's text carries ``digest`` (``inputs_digest()``): MyST-NB's cache is keyed on the code cells, and
    Sphinx re-reads a page whose source changed, so a change to the package or the results re-executes the
    chapter while a prose edit is rendered from the cache."""
    header = re.match(r"# ---\n(?:#.*\n)*?# ---\n", text)
    cut = header.end() if header else 0
    setup = (f"\n# %% tags=[\"remove-cell\"]\n"
             f"{SETUP_MARK}: mode {mode}, inputs {digest}\n"
             f"import os\n\nfrom softac.lab.site import use_last_state_progress_bars\n\n"
             f"os.chdir({str(BOOK)!r})\n"
             f"os.environ[\"SOFTAC_QUICK\"] = \"{1 if mode == 'quick' else 0}\"\n"
             "use_last_state_progress_bars()\n")
    return text[:cut] + setup + text[cut:]


SETUP_MARK = "# Added by softac.lab.site for the website"
_SETUP_CELL = re.compile(r"\n# %% tags=\[\"remove-cell\"\]\n" + re.escape(SETUP_MARK)
                         + r".*?\nuse_last_state_progress_bars\(\)\n", re.S)


def unstaged_chapter(staged: str) -> str:
    """The chapter's own source: ``staged_chapter``'s text without the cell it added."""
    return _SETUP_CELL.sub("", staged, count=1)


def use_last_state_progress_bars() -> None:
    """Make ``tqdm.auto.tqdm`` a bar that prints one line, its last state, when it closes (to stderr).

    For the website's execution (see ``staged_chapter``): Jupyter's widget bar needs its JavaScript from a CDN
    and a saved page shows the widget's first state (0%); a text bar leaves a line per redraw on the page."""
    import io

    import tqdm.auto
    import tqdm.std

    class LastStateBar(tqdm.std.tqdm):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **{"ascii": False, **kwargs, "file": io.StringIO()})  # redraws go nowhere

        def close(self):
            last_state = None if self.disable else str(self)
            super().close()
            if last_state is not None:
                print(last_state, file=sys.stderr)

    tqdm.auto.tqdm = LastStateBar


# --- the pages that are not chapters ---------------------------------------------------------------------------

def chapter_page(source: Path) -> str:
    """The docname of a chapter's page: chapters/01_maximum_entropy_rl."""
    return f"chapters/{source.stem}"


def landing_page(readme: str, chapters: list[Path], exercises: list[Path], findings: bool = False) -> str:
    """The README's title, opening paragraphs and LANDING_SECTIONS, with links to the notebooks pointed at their
    pages, followed by the book's table of contents (chapters in order, then the exercise sets, then the findings
    page where the book has one)."""
    parts = re.split(r"(?m)^## ", readme)
    opening, sections = parts[0], {p.split("\n", 1)[0].strip(): "## " + p for p in parts[1:]}
    text = opening.rstrip() + "\n\n" + "".join(sections[name].rstrip() + "\n\n"
                                                  for name in LANDING_SECTIONS if name in sections)
    for source in chapters:  # (book/NN_x.ipynb) -> (chapters/NN_x.py): MyST resolves a link to a source file
        text = text.replace(f"(book/{source.stem}.ipynb)", f"({chapter_page(source)}.py)")
    toc = ["```{toctree}", ":caption: Chapters", ":hidden:", "", *[f"{chapter_page(s)}" for s in chapters], "```",
           "", "```{toctree}", ":caption: Exercises", ":hidden:", "", *[f"exercises/{s.stem}" for s in exercises],
           "```", ""]
    if findings:
        toc += ["```{toctree}", ":caption: Findings", ":hidden:", "", FINDINGS, "```", ""]
        text += ("\nThe [findings](findings.md) page lists every comparison declared before its runs, with its "
                 "verdict.\n\n")
    return text + "\n".join(toc)


def exercise_page(source: Path) -> str:
    """An exercise set's page: the functions to write, the command that grades them, and the file to fill in."""
    import ast

    code = source.read_text()
    chapter = source.stem[:4]  # ch01
    number = int(chapter[2:])
    functions = [node for node in ast.parse(code).body if isinstance(node, ast.FunctionDef)]
    listed = [f"* `{f.name}`: {_plain(ast.get_docstring(f) or '')}" for f in functions]
    chapter_link = next((f"[chapter {number}](../{chapter_page(c)}.py)" for c in chapter_sources()
                         if int(c.stem[:2]) == number), f"chapter {number}")
    fence = "`" * max(3, 1 + max((len(m) for m in re.findall(r"`+", code)), default=0))
    return "\n".join([
        f"# Exercises, chapter {number}", "",
        f"The functions to write for {chapter_link} (its last section says what each one asks):", "", *listed, "",
        f"Fill in each `TODO` in `exercises/{source.name}`, then grade your work from the repository's root:", "",
        "```bash", f"softac grade {chapter}", "```", "",
        "Each exercise is reported as passed, failed (with what was expected and what came back) or not attempted. "
        f"The reference answers are in `solutions/{source.name}`.", "",
        "## The file to fill in", "", f"`exercises/{source.name}`:", "",
        f"{fence}python", code.rstrip(), fence, ""])


def _plain(docstring: str) -> str:
    """A docstring's first paragraph as one line of Markdown that shows it literally."""
    first = " ".join(docstring.split("\n\n")[0].split())
    return re.sub(r"([\\`*_{}\[\]<>#$|~])", r"\\\1", first)


def _write_if_changed(path: Path, text: str) -> None:
    """Sphinx rebuilds a page whose source is newer: leave unchanged files (and their times) alone."""
    if not path.exists() or path.read_text() != text:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


def stage(src: Path, mode: str) -> list[str]:
    """Write the Sphinx source folder ``src``; return its docnames. Files no longer in the book are removed."""
    chapters, exercises = chapter_sources(), exercise_sources()
    if not chapters:
        raise BookError(f"no chapters (book/NN_*.py) under {BOOK}")
    plan_path = BOOK / "runs.toml"
    pages = {"index.md": landing_page(README.read_text(), chapters, exercises, findings=plan_path.exists())}
    if plan_path.exists():
        from softac.lab.findings import findings_page

        pages[f"{FINDINGS}.md"] = findings_page(plan_path, BOOK / "results",
                                                {int(c.stem[:2]): chapter_page(c) for c in chapters})
    digest = inputs_digest()
    pages.update({f"{chapter_page(c)}.py": staged_chapter(c.read_text(), mode, digest) for c in chapters})
    pages.update({f"exercises/{e.stem}.md": exercise_page(e) for e in exercises})
    for name, text in pages.items():
        _write_if_changed(src / name, text)
    for path in [*src.rglob("*.py"), *src.rglob("*.md")]:
        if path.relative_to(src).as_posix() not in pages:
            path.unlink()
    return [name.rsplit(".", 1)[0] for name in pages]


# --- a chapter that fails to execute ---------------------------------------------------------------------------

def failed_cell(notebook, staged: str) -> dict:
    """Where a staged chapter's execution stopped, read from the notebook as nbclient left it.

    notebook: the executed cells (an nbformat notebook, or its JSON as a dict); staged: the text it was read from
    (``staged_chapter``'s). The failing cell is the first code cell with an error output, or without one (a
    timeout) the last cell that started. Returns ``{"index", "cell", "line", "first_line", "raised", "error"}``:
    ``index`` is its index in ``notebook``; ``cell`` counts the chapter's own cells from 1, as Jupyter shows
    book/NN_*.ipynb (0 is the setup cell ``staged_chapter`` adds); ``line`` is the line of book/NN_*.py that raised
    (the cell's first line if the traceback does not say; None if the cell is not found there); ``first_line`` is
    the cell's first non-blank line and ``raised`` the line that raised (None if unknown), stripped; ``error`` is
    the error's last line, ``"AssertionError: ..."`` (None for a timeout, which leaves no error output)."""
    cells = notebook["cells"]
    code = [i for i, cell in enumerate(cells) if cell["cell_type"] == "code"]
    errors = [i for i in code if any(out["output_type"] == "error" for out in cells[i].get("outputs", []))]
    started = [i for i in code if cells[i].get("execution_count") is not None]
    if not errors and not started:
        return {"index": None, "cell": None, "line": None, "first_line": None, "raised": None, "error": None}
    index = errors[0] if errors else started[-1]
    source = _cell_source(cells[index])
    is_setup = [SETUP_MARK in _cell_source(cell) for cell in cells]
    position = 0 if is_setup[index] else sum(not setup for setup in is_setup[:index + 1])

    line = None
    if not is_setup[index]:  # a code cell's source is in the chapter's verbatim: find each, in order, up to this one
        chapter, after = unstaged_chapter(staged), 0
        for i in code[:code.index(index) + 1]:
            found = -1 if is_setup[i] else chapter.find(_cell_source(cells[i]), after)
            after = found + len(_cell_source(cells[i])) if found >= 0 else after
        if found >= 0:
            line = chapter.count("\n", 0, found) + 1

    error, raised = None, None
    for out in cells[index].get("outputs", []):
        if out["output_type"] == "error":
            traceback = _strip_ansi("\n".join(out.get("traceback", [])))
            in_cell = re.search(r"Cell In\[\d+\], line (\d+)", traceback)  # IPython's frame for the cell itself
            if in_cell and 0 < int(in_cell.group(1)) <= len(source.splitlines()):
                raised = source.splitlines()[int(in_cell.group(1)) - 1].strip()
                if line is not None:
                    line += int(in_cell.group(1)) - 1
            evalue = (out.get("evalue") or "").strip().splitlines()
            error = _shortened(out["ename"] + (f": {evalue[0]}" + (" ..." if len(evalue) > 1 else "")
                                               if evalue else ""), 200)
            break
    first_line = next((text.strip() for text in source.splitlines() if text.strip()), "")
    return {"index": index, "cell": position, "line": line, "first_line": _shortened(first_line, 80),
            "raised": raised and _shortened(raised, 80), "error": error}


def _cell_source(cell) -> str:
    source = cell["source"]
    return source if isinstance(source, str) else "".join(source)


def _strip_ansi(text: str) -> str:
    return re.sub(r"\x1b\[[0-9;]*[A-Za-z]", "", text)


def _shortened(text: str, width: int) -> str:
    return text if len(text) <= width else text[:width - 3] + "..."


class ChapterFailed(BookError):
    """Chapters failed to execute (``failures``: site/_ext/softac_failures.py's records); the message names each
    chapter's file, line and cell, and the error, one line apiece."""

    def __init__(self, failures: list[dict], html: Path, kept_going: bool):
        self.failures, self.html, self.kept_going = failures, html, kept_going
        n = len(failures)
        if kept_going:
            head = (f"{n} chapter{'s' * (n > 1)} failed to execute; the rest of the site is built in {_shown(html)}, "
                    f"the failure shown on {'their pages' if n > 1 else 'its page'}:")
        else:
            head = "a chapter failed to execute, so the build stopped (--keep-going builds the other chapters):"
        lines = [head, *(f"  {describe_failure(failure)}" for failure in failures)]
        reports = [str(_shown(Path(f["traceback_file"]))) for f in failures if f.get("traceback_file")]
        if reports:
            lines.append(f"  full traceback{'s' * (len(reports) > 1)}: {', '.join(reports)}")
        super().__init__("\n".join(lines))


def describe_failure(failure: dict) -> str:
    """One failure as one line: ``book/04_x.py:312: cell 17 (`assert ...`): AssertionError: ...``, with the line
    that raised (or the cell's first line when the traceback does not say)."""
    where = f"{failure_source(failure)}:{failure['line']}" if failure.get("line") else str(failure_source(failure))
    if failure.get("cell") is None:
        cell = "no cell ran"
    elif failure["cell"] == 0:
        cell = "the setup cell softac.lab.site adds"
    else:
        cell = f"cell {failure['cell']} (`{failure.get('raised') or failure['first_line']}`)"
    return f"{where}: {cell}: {failure.get('error') or 'failed'}"


def failure_source(failure: dict) -> Path:
    """The chapter file of a failure record, as a reader would type it."""
    return _shown(BOOK / f"{Path(failure['docname']).name}.py")


def _shown(path: Path) -> Path:
    """``path`` relative to the working folder when it is inside it (as a reader would type it)."""
    try:
        return Path(path).resolve().relative_to(Path.cwd().resolve())
    except ValueError:
        return Path(path)


# --- building ---------------------------------------------------------------------------------------------------

def _require_book_extra() -> None:
    missing = [name for name in ("sphinx", "myst_nb", "sphinx_book_theme", "mathjax", "jupytext")
               if _find_spec(name) is None]
    if missing:
        raise BookError(f"the book's build needs the [book] extra ({', '.join(missing)} missing): "
                        "pip install -e \".[book]\"")
    if not (SITE / "conf.py").exists():
        raise BookError(f"no {SITE / 'conf.py'}: build the book from a clone of the repository")


def _find_spec(name: str):
    import importlib.util

    return importlib.util.find_spec(name)


def build(mode: str = "full", out: Path | None = None, rerun: bool = False, quiet: bool = False,
          keep_going: bool = False) -> Path:
    """Build the website in ``mode`` ("full" or "quick") under ``out``/<mode>; return the html folder.

    ``rerun`` empties the execution cache first (every chapter executes again). A chapter that fails to execute
    raises ChapterFailed: at once, with no site written, or with ``keep_going`` after the rest of the site is
    built, that chapter's page showing the failure."""
    if mode not in MODES:
        raise BookError(f"unknown mode {mode!r}; choose from {', '.join(MODES)}")
    _require_book_extra()
    root = Path(out or DEFAULT_OUT).resolve() / mode  # Sphinx runs in the repository: not relative to this folder
    src, html, doctrees, cache = root / "src", root / "html", root / "doctrees", root / "jupyter_cache"
    if rerun:
        shutil.rmtree(cache, ignore_errors=True)
        shutil.rmtree(doctrees, ignore_errors=True)
    (root / BUILT).unlink(missing_ok=True)
    (root / FAILURES).unlink(missing_ok=True)
    stage(src, mode)
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))  # MuJoCo renders offscreen
    if mode == "quick":
        env["SOFTAC_QUICK"] = "1"
    else:
        env.pop("SOFTAC_QUICK", None)
    command = [sys.executable, "-m", "sphinx", "-b", "html", "-c", str(SITE), str(src), str(html),
               "-d", str(doctrees), "-D", f"nb_execution_cache_path={cache}", "-W",
               "-D", f"softac_failures_file={root / FAILURES}", "-D", f"softac_keep_going={int(keep_going)}"]
    if quiet:
        command.append("-q")
    started = time.perf_counter()
    done = subprocess.run(command, env=env, cwd=REPO)
    failures = json.loads((root / FAILURES).read_text()) if (root / FAILURES).exists() else []
    if failures:
        raise ChapterFailed(failures, html, keep_going)
    if done.returncode != 0:
        raise BookError(f"sphinx-build failed (exit {done.returncode}); its messages are above")
    seconds = time.perf_counter() - started
    (root / BUILT).write_text(json.dumps({"mode": mode, "inputs": inputs_digest(), "seconds": round(seconds, 1),
                                          "finished": time.strftime("%Y-%m-%d %H:%M:%S %z")}) + "\n")
    if not quiet:
        print(f"built {html / 'index.html'} in {seconds:.0f} s ({mode} mode)")
    return html


# --- animations -------------------------------------------------------------------------------------------------

def policy_animation(agent, env_id: str, path, seconds: float = 5.0, fps: float = 20.0, seed: int = 0,
                     size=(240, 320)) -> Path:
    """The first ``seconds`` of one deterministic episode of ``agent`` on ``env_id`` (less if it ends first), as a
    looping GIF at ``path`` that plays at the simulator's own speed, about ``fps`` frames a second.

    A frame is kept every ``round(1 / (fps * dt))`` environment steps (``dt = env.unwrapped.dt``: 0.05 s for
    HalfCheetah, 0.008 s for Hopper) and shown for that many steps' time, rounded to the GIF's hundredths of a
    second (Hopper's 48 ms become 50); browsers slow down frames shorter than 20 ms, so ``fps`` is at most 50. Unlike ``softac.lab.results.filmstrip``'s fixed view, the camera
    tracks the robot's root body, which a running robot would otherwise leave within seconds."""
    import imageio.v3 as iio  # gymnasium[mujoco] installs imageio
    import mujoco

    from softac.envs import make_env
    from softac.lab.results import episode_frames

    if not (seconds > 0 and 0 < fps <= 50):
        raise ValueError(f"an animation needs seconds > 0 and 0 < fps <= 50, got seconds={seconds}, fps={fps}")
    env = make_env(env_id, render_mode="rgb_array", height=size[0], width=size[1])
    dt = env.unwrapped.dt
    every = max(1, round(1 / (fps * dt)))
    n_frames = max(2, round(seconds / (every * dt)))
    renderer = env.unwrapped.mujoco_renderer
    if renderer.camera_id is None or renderer.camera_id < 0:  # no camera of the model's own (a named one, like the
        camera = dict(renderer.default_cam_config or {})     # biped's trackcom "track", already follows the robot)
        camera.setdefault("trackbodyid", 1)  # body 1: the robot's root (torso); body 0 is the world
        camera["type"] = mujoco.mjtCamera.mjCAMERA_TRACKING  # keep the robot's own distance and elevation
        renderer.default_cam_config = camera
        renderer.camera_id = None  # with -1 (the default) every render resets the camera to a free, fixed view
    frames = episode_frames(env, agent, n_frames, every, seed)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    frame_ms = 10 * max(2, round(100 * dt * every))  # a GIF's delays are whole hundredths of a second
    iio.imwrite(path, frames, extension=".gif", duration=frame_ms, loop=0)
    return path


def show_animations(animations: dict, width: int = 320):
    """GIFs as one notebook output, side by side with their captions: ``{caption: path}``.

    The files are embedded in the page (data: URLs), so it needs no player, no copy beside it and no network."""
    from html import escape

    from IPython.display import HTML

    figures = []
    for caption, path in animations.items():
        data = base64.b64encode(Path(path).read_bytes()).decode()
        figures.append(f'<figure style="margin: 0 1em 1em 0"><img src="data:image/gif;base64,{data}" width="{width}" '
                       f'alt="{escape(str(caption))}"><figcaption>{escape(str(caption))}</figcaption></figure>')
    return HTML(f'<div style="display: flex; flex-wrap: wrap">{"".join(figures)}</div>')


# --- the command line -------------------------------------------------------------------------------------------

def add_cli(subparsers):
    p = subparsers.add_parser("book", help="the book as a website: build it, check it in a headless browser")
    sub = p.add_subparsers(dest="book_command", metavar="ACTION", required=True)
    b = sub.add_parser("build", help="render every chapter (executed, cached) into build/book/<mode>/html")
    b.add_argument("--quick", action="store_true", help="SOFTAC_QUICK=1: tiny budgets, seconds a chapter (CI)")
    b.add_argument("--out", default=None, help="output folder (default build/book)")
    b.add_argument("--rerun", action="store_true", help="empty the execution cache: execute every chapter again")
    b.add_argument("--keep-going", action="store_true",
                   help="a chapter that fails to execute does not stop the build: its page shows the failure "
                        "(the build still fails)")
    b.set_defaults(func=_cli_build)
    c = sub.add_parser("check", help="open every built page in headless Chromium and check what a reader sees")
    c.add_argument("--quick", action="store_true", help="check the quick-mode build")
    c.add_argument("--out", default=None, help="the build's output folder (default build/book)")
    c.add_argument("--chromium", default=None, help="the browser (default: chromium on PATH, or $CHROMIUM)")
    c.set_defaults(func=_cli_check)


def _cli_build(args) -> int:
    try:
        build("quick" if args.quick else "full", Path(args.out) if args.out else None, rerun=args.rerun,
              keep_going=args.keep_going)
    except ChapterFailed as failed:  # not a usage error (exit 2): the message's lines are kept
        print(f"softac: error: {failed}", file=sys.stderr)
        return 1
    except BookError as err:
        from softac.errors import CLIError

        raise CLIError(str(err)) from None
    return 0


def _cli_check(args) -> int:
    from softac.errors import CLIError

    mode = "quick" if args.quick else "full"
    html = Path(args.out or DEFAULT_OUT) / mode / "html"
    if not (html / "index.html").exists():
        raise CLIError(f"no built site at {html}: run softac book build{' --quick' if args.quick else ''} first")
    failures = html.parent / FAILURES
    if failures.exists() and json.loads(failures.read_text()):
        named = ", ".join(str(failure_source(f)) for f in json.loads(failures.read_text()))
        raise CLIError(f"the last build into {html.parent} had chapters that failed to execute ({named}): fix them "
                       f"and run softac book build{' --quick' if args.quick else ''} again")
    if not (html.parent / BUILT).exists():
        raise CLIError(f"the last build into {html.parent} did not finish (no {BUILT}), so its pages may not be the "
                       f"sources': run softac book build{' --quick' if args.quick else ''} again")
    command = [sys.executable, str(SITE / "check.py"), str(html), "--screenshots", str(html.parent / "screenshots")]
    if args.chromium:
        command += ["--chromium", args.chromium]
    return subprocess.run(command).returncode

"""Which display equations of a chapter are too wide for the site: `python site/display_widths.py book/NN_name.py`.

For an author, without a rebuild: typesets every `$$ ... $$` display of the given chapter sources with the built
site's own MathJax and CSS (a build must exist: `softac book build`, or `--site` for another), in the column a
chapter page has at a laptop's width (1366 px) and a phone's (390 px), measured on a built chapter page. A display is
printed when it is wider than that column, with its ratio to it and a verdict: `shrinks to fit` when the site's rule
(site/_static/softac.js) sets it small enough to fit, `MUST BREAK` when not: break it into `aligned` lines, or
`site/check.py` fails the page. Exit status 0 when nothing must be broken, 1 otherwise.
"""
from __future__ import annotations

import argparse
import html
import os
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import check  # noqa: E402  (site/check.py: the browser and the server)

STATIC = Path(__file__).resolve().parent / "_static"
TAG = re.compile(r"\\tag\{([^{}]+)\}")


def smallest_scales() -> dict[int, float]:
    """The smallest size softac.js sets a display to, at each of the check's widths (read from the script itself)."""
    script = (STATIC / "softac.js").read_text()
    scale = {name: float(value) for name, value in re.findall(r"(SMALLEST_\w+) = ([0-9.]+)", script)}
    phone = int(re.search(r"PHONE = (\d+)", script).group(1))
    return {size["width"]: scale["SMALLEST_PHONE"] if size["width"] < phone else scale["SMALLEST_LAPTOP"]
            for size in check.WIDTHS}


def displays(source: Path) -> list[str]:
    """The `$$ ... $$` displays of a py:percent chapter's markdown cells, in order."""
    lines = [line[2:] if line.startswith("# ") else "" if line == "#" else "\0" for line in source.read_text().splitlines()]
    return re.findall(r"\$\$(.+?)\$\$", "\n".join(lines), re.S)


def test_page(head: str, sources: list[Path]) -> str:
    """One page of every display, numbered as the site numbers them, in a bare column whose width is set later."""
    body = []
    for source in sources:
        chapter, k = int(source.name[:2]), 0
        for tex in displays(source):
            name = TAG.search(tex).group(1) if TAG.search(tex) else "(untagged)"
            if TAG.search(tex):
                k += 1
                tex = TAG.sub(lambda _: f"\\tag{{{chapter}.{k}}}", tex)
            body.append(f'<div class="math notranslate nohighlight" data-name="{html.escape(source.stem[:2])} '
                        f'{html.escape(name)}">\\[{html.escape(tex)}\\]</div>')
    # each display at its own size: softac.js, which the head loads, would set the wide ones smaller
    return (head + "<style>article div.math { font-size: inherit !important; }</style></head>"
            '<body><article class="bd-article" id="column">' + "\n".join(body) + "</article></body></html>")


COLUMN = "(() => { const m = document.querySelector('article div.math'); return m ? m.clientWidth : 0; })()"
WIDTHS = r"""
(async () => {
  if (window.MathJax && MathJax.startup) await MathJax.startup.promise;
  await new Promise(done => requestAnimationFrame(() => requestAnimationFrame(done)));
  return [...document.querySelectorAll('div.math')].map(b => [b.dataset.name, b.scrollWidth,
      b.querySelector('mjx-merror') ? b.querySelector('mjx-merror').getAttribute('data-mjx-error') : null,
      (b.querySelector('mjx-assistive-mml') || b).textContent.slice(0, 60)]);
})()
"""


def measure(sources: list[Path], site: Path, chromium: str) -> list[dict]:
    """Each display wider than a chapter's column at either width (or failing to typeset)."""
    chapters = sorted((site / "chapters").glob("*.html"))
    if not chapters:
        raise SystemExit(f"display_widths: no built chapter page in {site / 'chapters'}: run `softac book build`")
    page = chapters[0].read_text()
    head = page[: page.index("</head>")].replace('="../', '="/')
    name = f"_display_widths_{os.getpid()}.html"
    (site / name).write_text(test_page(head, sources))
    server, base = check.serve(site)
    browser = check.Browser(chromium)
    smallest, found = smallest_scales(), []
    try:
        for size in check.WIDTHS:
            browser.resize(size)
            browser.open(base + "chapters/" + chapters[0].name)
            browser.evaluate(check.FIRST_VIEW)
            column = browser.evaluate(COLUMN)  # a chapter's own column at this width
            browser.open(base + name)
            browser.evaluate(f"document.getElementById('column').style.cssText = 'width: {column}px; padding: 0; "
                             "margin: 0'")
            for label, width, error, text in browser.evaluate(WIDTHS):
                ratio = width / column
                if error or ratio > 1.0:
                    found.append({"width": size["width"], "display": label, "ratio": ratio, "text": text,
                                  "verdict": f"MATHJAX ERROR {error}" if error else
                                  "MUST BREAK" if ratio * smallest[size["width"]] > 1.0 else "shrinks to fit"})
    finally:
        browser.close()
        server.shutdown()
        (site / name).unlink(missing_ok=True)
    return found


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sources", nargs="+", type=Path, help="chapter sources (book/NN_name.py)")
    parser.add_argument("--site", type=Path, default=Path("build/book/full/html"), help="a built site")
    parser.add_argument("--chromium", help="the browser (default: Debian's chromium)")
    args = parser.parse_args(argv)
    chromium = check.find_chromium(args.chromium)
    if chromium is None:
        raise SystemExit("display_widths: no Chromium found: apt-get install -y chromium, or pass --chromium")
    for source in args.sources:
        if not source.is_file():
            raise SystemExit(f"display_widths: no such chapter source: {source}")
    found = measure(args.sources, args.site, chromium)
    for row in found:
        print(f"{row['width']:>5} px  {row['display']:36s} {row['ratio']:4.2f}x its column  {row['verdict']:16s} "
              f"{row['text']}")
    must = sum(row["verdict"] != "shrinks to fit" for row in found)
    print(f"{must} display(s) must be broken")
    return 1 if must else 0


if __name__ == "__main__":
    sys.exit(main())

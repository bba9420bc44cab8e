"""A reader's check of the built book, in a real browser: `python site/check.py build/book/full/html`.

Serves the built site on 127.0.0.1 (a free port), opens every page in headless Chromium (Debian's package,
driven over the Chrome DevTools protocol through the `websockets` package; nothing is downloaded) at a laptop's
width, and reports, per page:

* console: every console error, uncaught exception and failed request while the page loads and typesets;
* math: MathJax finished, every math element was typeset, no MathJax error box, no raw `$$` or `\\tag{` left in the
  text a reader sees (code blocks excepted);
* fit, at a laptop's width (1366 px) and a phone's (390 px): no display equation, inline formula, code or output
  line is cut off at either edge of its column or of the screen; a code or output line wider than its column
  scrolls, from its start, with a scrollbar the reader can see; a display equation fits its column whole (after
  the site's own rule, softac.js, has set a slightly wide one smaller), since one that scrolls is read in parts;
* code: every code cell has a copy button, and no icon is left unrendered;
* images: every image has loaded with a non-zero natural size;
* links: every internal link leads to a page that exists, and its #fragment to an element on that page;
* toc: the page is in the book's table of contents (left), and each of its sections and subsections is in the
  page's own table of contents (right).

Each page's weight is measured as it loads (bytes over the network, nothing cached): the first view (until the page
has loaded and typeset) and the whole page (every image loaded). Screenshots go to --screenshots: `<page>.png` (the
first screen) and `<page>-full.png` (the whole page at half scale) at 1366 px, `<page>-390.png` (the first screen
at 390 px), and `<page>-eq1.png` / `<page>-390-eq1.png` (the band of the screen that holds the page's first
display equation, at each width).
Exit status 0 when every page passes, 1 otherwise.
"""
from __future__ import annotations

import argparse
import base64
import functools
import http.server
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.parse
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path

LAPTOP = {"width": 1366, "height": 768}
PHONE = {"width": 390, "height": 844}
WIDTHS = (LAPTOP, PHONE)
FULL_PAGE_SCALE = 0.5
MAX_FULL_PAGE_PX = 16_000  # Chromium's limit on a captured texture; taller pages are cut there
PAGE_TIMEOUT_S = 60.0
# Resolves once the page has typeset and shown what it loads at once (the images it defers wait for ALL_IMAGES).
FIRST_VIEW = r"""
(async () => {
  if (window.MathJax && MathJax.startup && MathJax.startup.promise) { await MathJax.startup.promise; }
  await Promise.all([...document.images].filter(img => img.loading !== 'lazy').map(img => img.complete ? null :
      new Promise(done => { img.addEventListener('load', done); img.addEventListener('error', done); })));
  await new Promise(done => setTimeout(() => requestAnimationFrame(() => requestAnimationFrame(done)), 500));
  return true;
})()
"""
# Loads the images a page defers (loading="lazy") and waits for them: every image is checked and weighed.
ALL_IMAGES = r"""
(async () => {
  const lazy = [...document.images].filter(img => img.loading === 'lazy');
  lazy.forEach(img => { img.loading = 'eager'; });
  await Promise.all(lazy.map(img => img.complete && img.naturalWidth ? null : new Promise(done => {
      img.addEventListener('load', done); img.addEventListener('error', done); setTimeout(done, 20000); })));
  return lazy.length;
})()
"""
# Resolves once the page has had time to finish its transitions (the theme's are 0.3 s) and has drawn twice.
SETTLED = "new Promise(done => setTimeout(() => requestAnimationFrame(() => requestAnimationFrame(done)), 500))"


@dataclass
class PageReport:
    page: str  # path relative to the site root, e.g. chapters/04_continuous_sac.html
    problems: dict[str, list[str]] = field(default_factory=dict)
    seconds: float = 0.0
    counts: dict[str, int] = field(default_factory=dict)
    weight_first_view: int = 0  # bytes over the network until the page had loaded and typeset
    weight: int = 0  # ... and once every image had loaded

    def add(self, check: str, problem: str) -> None:
        self.problems.setdefault(check, []).append(problem)

    @property
    def ok(self) -> bool:
        return not self.problems


def find_chromium(explicit: str | None = None) -> str | None:
    for candidate in (explicit, os.environ.get("CHROMIUM"), "chromium", "chromium-browser", "google-chrome"):
        if candidate and shutil.which(candidate):
            return shutil.which(candidate)
    return None


# --- serving -----------------------------------------------------------------------------------------------------

class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


def serve(root: Path) -> tuple[http.server.ThreadingHTTPServer, str]:
    """Serve ``root`` on 127.0.0.1 at a free port, in a daemon thread; return the server and its base URL."""
    handler = functools.partial(_QuietHandler, directory=str(root))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, f"http://127.0.0.1:{server.server_address[1]}/"


# --- the browser ---------------------------------------------------------------------------------------------------

class Browser:
    """Headless Chromium with one tab, spoken to over the DevTools protocol (one websocket, one message at a time)."""

    def __init__(self, chromium: str):
        from websockets.sync.client import connect

        self.profile = tempfile.mkdtemp(prefix="softac-chromium-")
        flags = ["--headless=new", "--disable-gpu", "--no-first-run", "--no-default-browser-check",
                 "--remote-debugging-port=0", "--remote-debugging-address=127.0.0.1", f"--user-data-dir={self.profile}",
                 f"--window-size={LAPTOP['width']},{LAPTOP['height']}", "--mute-audio"]  # scrollbars shown: checked
        if hasattr(os, "geteuid") and os.geteuid() == 0:
            flags.append("--no-sandbox")  # Chromium refuses to start as root with its sandbox
        self.process = subprocess.Popen([chromium, *flags, "about:blank"], stdout=subprocess.DEVNULL,
                                        stderr=subprocess.DEVNULL)
        port_file = Path(self.profile) / "DevToolsActivePort"
        deadline = time.monotonic() + 30
        while not (port_file.exists() and port_file.read_text().count("\n") >= 1):
            if self.process.poll() is not None or time.monotonic() > deadline:
                self.close()
                raise RuntimeError(f"{chromium} did not start its DevTools endpoint")
            time.sleep(0.05)
        port = int(port_file.read_text().split()[0])
        targets = json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list"))
        page = next(t for t in targets if t["type"] == "page")
        # Entered by hand: the connection lives as long as this object (close() leaves it).
        self.socket = connect(page["webSocketDebuggerUrl"], max_size=None, open_timeout=30).__enter__()
        self.next_id = 0
        self.events: list[dict] = []
        for domain in ("Page", "Runtime", "Log", "Network"):
            self.call(f"{domain}.enable")
        self.call("Network.setCacheDisabled", cacheDisabled=True)  # each page weighed as a first visit
        self.size = LAPTOP
        self.resize(LAPTOP)

    def resize(self, size: dict) -> None:
        """The window's size (CSS px); not a mobile emulation, whose overlay scrollbars take no room and so could
        not be checked."""
        self.size = size
        self.call("Emulation.setDeviceMetricsOverride", width=size["width"], height=size["height"],
                  deviceScaleFactor=1, mobile=False)

    def call(self, method: str, timeout: float = PAGE_TIMEOUT_S, **params) -> dict:
        """Send one command and wait for its reply; events that arrive meanwhile are kept in self.events."""
        self.next_id += 1
        self.socket.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        deadline = time.monotonic() + timeout
        while True:
            message = json.loads(self.socket.recv(timeout=max(0.01, deadline - time.monotonic())))
            if message.get("id") == self.next_id:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message["result"]
            if "method" in message:
                self.events.append(message)

    def wait_for(self, event: str, timeout: float = PAGE_TIMEOUT_S) -> None:
        deadline = time.monotonic() + timeout
        while not any(e["method"] == event for e in self.events):
            message = json.loads(self.socket.recv(timeout=max(0.01, deadline - time.monotonic())))
            if "method" in message:
                self.events.append(message)

    def evaluate(self, expression: str, timeout: float = PAGE_TIMEOUT_S):
        """The value of a JavaScript expression (awaited when it is a promise), as JSON."""
        result = self.call("Runtime.evaluate", timeout=timeout, expression=expression, awaitPromise=True,
                           returnByValue=True)
        if "exceptionDetails" in result:
            raise RuntimeError(f"script failed: {result['exceptionDetails'].get('text')} "
                               f"{result['exceptionDetails'].get('exception', {}).get('description', '')}")
        return result["result"].get("value")

    def open(self, url: str) -> None:
        self.events.clear()
        self.call("Page.navigate", url=url)
        self.wait_for("Page.loadEventFired")

    def screenshot(self, path: Path, full_page: bool = False) -> None:
        if full_page:
            # A window as tall as the page, settled before the capture: captureBeyondViewport alone resizes it
            # during the capture, and the theme's sidebars, still moving, left some pages shifted half a screen.
            width, height = self.evaluate("[document.documentElement.scrollWidth, document.documentElement.scrollHeight]")
            height = min(height, int(MAX_FULL_PAGE_PX / FULL_PAGE_SCALE))
            self.call("Emulation.setDeviceMetricsOverride", width=self.size["width"], height=height,
                      deviceScaleFactor=1, mobile=False)
            try:
                self.evaluate(SETTLED)
                shot = self.call("Page.captureScreenshot", format="png",
                                 clip={"x": 0, "y": 0, "width": width, "height": height, "scale": FULL_PAGE_SCALE})
            finally:
                self.resize(self.size)
        else:
            self.evaluate("window.scrollTo(0, 0)")
            shot = self.call("Page.captureScreenshot", format="png")
        path.write_bytes(base64.b64decode(shot["data"]))

    def screenshot_band(self, path: Path, selector: str, margin: int = 24) -> bool:
        """The screen's full width around the first element matching ``selector`` (False if there is none)."""
        box = self.evaluate(f"""(async () => {{
            const e = document.querySelector({json.dumps(selector)});
            if (!e) return null;
            e.scrollIntoView({{block: 'center'}});
            await {SETTLED};
            const r = e.getBoundingClientRect();
            return [r.top + window.scrollY, r.height, document.documentElement.clientWidth];
        }})()""")
        if not box:
            return False
        top, height, width = box
        shot = self.call("Page.captureScreenshot", format="png", clip={
            "x": 0, "y": max(0, top - margin), "width": width, "height": height + 2 * margin, "scale": 1})
        path.write_bytes(base64.b64decode(shot["data"]))
        return True

    def bytes_loaded(self) -> int:
        """Bytes received over the network for the requests of the page opened last (headers included)."""
        return int(sum(e["params"].get("encodedDataLength", 0) for e in self.events
                       if e["method"] == "Network.loadingFinished"))

    def close(self) -> None:
        try:
            self.socket.close()
        except Exception:
            pass
        self.process.terminate()
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
        shutil.rmtree(self.profile, ignore_errors=True)


# --- what a page must show -----------------------------------------------------------------------------------

# Runs in the page once it has loaded; returns what the checks below judge.
PAGE_FACTS = r"""
(async () => {
  const mathjax = !!(window.MathJax && MathJax.startup && MathJax.startup.promise);
  if (mathjax) { await MathJax.startup.promise; }
  await Promise.all([...document.images].map(img => img.complete ? null :
      new Promise(done => { img.addEventListener('load', done); img.addEventListener('error', done); })));
  const article = document.querySelector('article') || document.body;
  const prose = article.cloneNode(true);
  prose.querySelectorAll('pre, code, script, style, mjx-container, mjx-assistive-mml').forEach(e => e.remove());
  const math = [...article.querySelectorAll('.math')];
  const sections = [...article.querySelectorAll('section[id] > h2, section[id] > h3')].map(h => ({
      level: h.tagName, id: h.parentElement.id, text: h.textContent.replace(/[#¶]\s*$/, '').trim()}));
  const pageToc = [...document.querySelectorAll('.bd-toc-nav a[href^="#"], #pst-page-toc-nav a[href^="#"]')]
      .map(a => decodeURIComponent(a.getAttribute('href').slice(1)));
  const bookToc = [...document.querySelectorAll('.bd-sidebar-primary nav a[href]')].map(a => ({
      href: a.href.split('#')[0], text: a.textContent.trim()}));
  const title = (article.querySelector('h1') || {textContent: ''}).textContent.replace(/[#¶]\s*$/, '').trim();
  return {
    mathjax, title, sections, pageToc, bookToc,
    url: location.href.split('#')[0],
    mathElements: math.length,
    untypeset: math.filter(m => !m.querySelector('mjx-container')).map(m => m.textContent.slice(0, 80)),
    mathErrors: [...document.querySelectorAll('mjx-merror')].map(e => e.getAttribute('data-mjx-error') || e.textContent),
    // a display wider than its column scrolls, unless it starts left of the column: that part no reader can reach
    codeCells: document.querySelectorAll('div.cell_input').length,
    codeCellsWithoutCopy: [...document.querySelectorAll('div.cell_input')].filter(c => !c.querySelector('button.copybtn'))
        .map(c => (c.closest('[id]') ? '#' + c.closest('[id]').id + ': ' : '') + c.textContent.trim().slice(0, 60)),
    // the theme's icons are <i class="fa-..."> until Font Awesome's script swaps each for its <svg>
    unrenderedIcons: [...document.querySelectorAll('i[class*="fa-"], span[class^="fa-"], span[class*=" fa-"]')]
        .filter(e => !e.querySelector('svg') && getComputedStyle(e).display !== 'none').map(e => e.className),
    rawMath: (prose.innerText.match(/.{0,40}(\$\$|\\tag\{|\\begin\{|\\\[|\\\(|Math input error|Undefined control sequence).{0,40}/g) || []),
    images: [...document.images].map(img => ({src: img.currentSrc || img.src, w: img.naturalWidth, h: img.naturalHeight})),
    links: [...document.querySelectorAll('a[href]')].map(a => a.href),
  };
})()
"""


# Runs in the page at each width; returns what is cut off or hidden past its column. An element wider than its
# column is fine when the nearest box that clips it scrolls sideways, it starts within reach (a box scrolls only
# rightwards from its start) and the scrollbar takes room on the screen (a hidden one gives no cue).
FIT_FACTS = r"""
(async () => {
  await new Promise(done => setTimeout(() => requestAnimationFrame(() => requestAnimationFrame(done)), 300));
  if (window.softacFit) {  // the site's own fitting (softac.js), as its resize handler runs it
    window.softacFit();
    await new Promise(done => requestAnimationFrame(() => requestAnimationFrame(done)));
  }
  const article = document.querySelector('article') || document.body;
  const screen = document.documentElement.clientWidth;
  const clipper = el => {
    for (let e = el; e && e !== document.body && e !== document.documentElement; e = e.parentElement) {
      if (getComputedStyle(e).overflowX !== 'visible') return e;
    }
    return null;
  };
  const bar = e => {
    const s = getComputedStyle(e);
    return s.scrollbarWidth !== 'none' &&
        e.offsetHeight - e.clientHeight - parseFloat(s.borderTopWidth) - parseFloat(s.borderBottomWidth) > 2;
  };
  const where = el => {
    const holder = el.closest('[id]');
    return holder ? '#' + holder.id : '';
  };
  const problems = [];
  // lo, hi: the content's left and right edges on the screen. Each box around it that clips (overflow other than
  // visible) shows a part of it: within reach if the box scrolls to it (and shows its scrollbar), cut off if not;
  // what the box shows is what the boxes around it see. What is left must lie on the screen.
  // (a glyph's box may overhang its formula's by a pixel or two, as an accent does: 4 px are let pass)
  const slack = 4;
  const judge = (el, lo, hi, what, text) => {
    const cut = [];
    for (let e = el; e && e !== document.body && e !== document.documentElement && !cut.length; e = e.parentElement) {
      const s = getComputedStyle(e);
      if (s.overflowX === 'visible') continue;
      const r = e.getBoundingClientRect();
      const left = r.left + e.clientLeft, right = left + e.clientWidth;
      const scrolls = (s.overflowX === 'auto' || s.overflowX === 'scroll') && e.scrollWidth > e.clientWidth + 1;
      if (scrolls) {
        const start = left - e.scrollLeft, end = start + e.scrollWidth;
        if (lo < start - slack) cut.push('cut off on the left, before the start its box scrolls from');
        if (hi > end + slack) cut.push('cut off on the right, past the end its box scrolls to');
        if (!bar(e) && (lo < left - slack || hi > right + slack)) cut.push('wider than its box, which scrolls with no visible scrollbar');
      } else {
        if (lo < left - slack) cut.push('cut off on the left edge of its box');
        if (hi > right + slack) cut.push('cut off on the right edge of its box (hidden, not scrolling)');
      }
      lo = Math.max(lo, left); hi = Math.min(hi, right);
    }
    if (!cut.length && lo < -slack) cut.push('cut off at the left edge of the screen');
    if (!cut.length && hi > screen + slack) cut.push('runs past the right edge of the screen');
    for (const c of cut) problems.push(`${what} ${where(el)} ${c}: ${JSON.stringify(text.slice(0, 60))}`);
  };
  const extent = parts => {
    let lo = Infinity, hi = -Infinity;
    for (const p of parts) {
      const r = p.getBoundingClientRect();
      if (r.width > 0) { lo = Math.min(lo, r.left); hi = Math.max(hi, r.right); }
    }
    return [lo, hi];
  };
  const tex = m => (m.querySelector('mjx-assistive-mml') || m).textContent;
  for (const m of article.querySelectorAll('mjx-container[display="true"]')) {
    const [lo, hi] = extent(m.querySelectorAll('mjx-c'));
    if (lo < hi) judge(m, lo, hi, 'display', tex(m));
    // A display is read whole: one that scrolls, even with its scrollbar, shows a part at a time (break it into lines)
    const box = m.closest('div.math');
    if (box && /auto|scroll/.test(getComputedStyle(box).overflowX) && box.scrollWidth > box.clientWidth + 1)
      problems.push(`display ${where(m)} scrolls, ${box.scrollWidth - box.clientWidth} px wider than its ` +
                    `${box.clientWidth} px column: ${JSON.stringify(tex(m).slice(0, 60))}`);
  }
  for (const m of article.querySelectorAll('mjx-container:not([display="true"])')) {
    const [lo, hi] = extent(m.querySelectorAll('mjx-c'));
    if (lo < hi) judge(m, lo, hi, 'inline math', tex(m));
  }
  for (const pre of article.querySelectorAll('pre')) {
    if (pre.offsetParent === null) continue;  // not shown (a collapsed cell)
    const r = pre.getBoundingClientRect();
    const lo = r.left, hi = r.left + pre.clientLeft + Math.max(pre.scrollWidth, pre.clientWidth);
    const what = pre.closest('.cell_output') ? 'output line' : 'code line';
    judge(pre, lo, hi, what, pre.textContent.split('\n').reduce((a, b) => b.length > a.length ? b : a, ''));
  }
  for (const code of article.querySelectorAll('code')) {
    if (code.closest('pre') || code.offsetParent === null) continue;
    const [lo, hi] = extent(code.getClientRects ? [code] : []);
    if (lo < hi) judge(code, lo, hi, 'inline code', code.textContent);
  }
  const page = document.documentElement.scrollWidth;
  if (page > screen + slack) problems.push(`the page is ${page - screen} px wider than the screen (it scrolls sideways)`);
  return {problems, screen, displays: article.querySelectorAll('mjx-container[display="true"]').length,
          pres: article.querySelectorAll('pre').length};
})()
"""


def _console_problems(events: list[dict]) -> list[str]:
    problems = []
    for event in events:
        method, params = event["method"], event.get("params", {})
        if method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "assert"):
            text = " ".join(str(arg.get("value", arg.get("description", ""))) for arg in params.get("args", []))
            problems.append(f"console.{params['type']}: {text[:200]}")
        elif method == "Runtime.exceptionThrown":
            details = params.get("exceptionDetails", {})
            problems.append(f"uncaught: {details.get('exception', {}).get('description', details.get('text'))[:200]}")
        elif method == "Log.entryAdded" and params.get("entry", {}).get("level") == "error":
            entry = params["entry"]
            problems.append(f"{entry.get('source', 'log')}: {entry.get('text', '')[:160]} {entry.get('url', '')}")
        elif method == "Network.loadingFailed" and not params.get("canceled"):
            problems.append(f"request failed: {params.get('errorText')} ({params.get('type')})")
    return sorted(set(problems))


class LinkChecker:
    """Fetches each internal target once (from the local server) and knows which ids it has."""

    def __init__(self):
        self.pages: dict[str, tuple[int, set[str]]] = {}

    def target(self, url: str) -> tuple[int, set[str]]:
        if url not in self.pages:
            try:
                with urllib.request.urlopen(url, timeout=30) as reply:
                    body = reply.read()
                    status = reply.status
                kind = reply.headers.get_content_type()
            except urllib.error.HTTPError as err:
                self.pages[url] = (err.code, set())
                return self.pages[url]
            ids = set(re.findall(rb'\bid="([^"]+)"', body)) if kind == "text/html" else set()
            self.pages[url] = (status, {i.decode() for i in ids})
        return self.pages[url]

    def problems(self, links: list[str], base: str) -> list[str]:
        found = []
        for link in sorted(set(links)):
            if not link.startswith(base):
                continue  # external: not this site's to guarantee (and unreachable from here)
            address, _, fragment = link.partition("#")
            status, ids = self.target(address)
            relative = link[len(base):]
            if status != 200:
                found.append(f"{relative}: HTTP {status}")
            elif fragment and urllib.parse.unquote(fragment) not in ids:
                found.append(f"{relative}: no element with id {urllib.parse.unquote(fragment)!r} on that page")
        return found


def judge(facts: dict, report: PageReport, events: list[dict], links: LinkChecker, base: str) -> None:
    for problem in _console_problems(events):
        report.add("console", problem)
    if facts["mathElements"] and not facts["mathjax"]:
        report.add("math", f"{facts['mathElements']} math elements but MathJax did not load")
    for text in facts["untypeset"]:
        report.add("math", f"not typeset: {text!r}")
    for error in facts["mathErrors"]:
        report.add("math", f"MathJax error: {error}")
    for text in facts["codeCellsWithoutCopy"]:
        report.add("code", f"a code cell without a copy button: {text!r}")
    for name in sorted(set(facts["unrenderedIcons"])):
        report.add("code", f"an icon left unrendered (not in the site's Font Awesome subset?): {name}")
    for text in facts["rawMath"]:
        report.add("math", f"raw TeX in the text: {text!r}")
    for image in facts["images"]:
        if not (image["w"] > 0 and image["h"] > 0):
            report.add("images", f"did not load: {image['src'][:120]}")
    for problem in links.problems(facts["links"], base):
        report.add("links", problem)
    in_book_toc = [entry for entry in facts["bookToc"] if entry["href"] == facts["url"]]
    if facts["title"] and not in_book_toc:
        report.add("toc", f"page {facts['title']!r} is not in the book's table of contents")
    for section in facts["sections"]:
        if section["id"] not in facts["pageToc"]:
            report.add("toc", f"{section['level']} {section['text']!r} (#{section['id']}) is not in the page's "
                              "table of contents")
    report.counts.update({"math": facts["mathElements"], "images": len(facts["images"]),
                          "links": len(set(facts["links"])), "sections": len(facts["sections"]),
                          "code cells": facts["codeCells"]})


def judge_fit(fit: dict, report: PageReport, width: int) -> None:
    for problem in fit["problems"]:
        report.add(f"fit at {width} px", problem)


def site_pages(root: Path) -> list[str]:
    """Every page a reader reaches from the book (not Sphinx's search and index pages)."""
    pages = [p.relative_to(root).as_posix() for p in sorted(root.rglob("*.html"))]
    return [p for p in pages if p not in ("genindex.html", "search.html") and not p.startswith(("_", "."))]


def check_site(root: Path, chromium: str, screenshots: Path | None = None, pages: list[str] | None = None,
               log=print) -> list[PageReport]:
    root = Path(root)
    pages = pages if pages is not None else site_pages(root)
    server, base = serve(root)
    browser = Browser(chromium)
    links, reports = LinkChecker(), []
    try:
        for page in pages:
            report, started = PageReport(page), time.perf_counter()
            browser.resize(LAPTOP)
            name = page.removesuffix(".html").replace("/", "__")
            try:
                browser.open(base + page)
                browser.evaluate(FIRST_VIEW)
                report.weight_first_view = browser.bytes_loaded()
                browser.evaluate(ALL_IMAGES)
                facts = browser.evaluate(PAGE_FACTS)
                report.weight = browser.bytes_loaded()
                judge(facts, report, browser.events, links, base)
                # The page once loaded, at each width: the window resized, as a phone held upright (the theme's
                # layout is CSS; MathJax's is in em, whatever the width): a second load would double the time.
                for size in WIDTHS:
                    browser.resize(size)
                    judge_fit(browser.evaluate(FIT_FACTS), report, size["width"])
                    if screenshots is not None:
                        screenshots.mkdir(parents=True, exist_ok=True)
                        suffix = "" if size is LAPTOP else f"-{size['width']}"
                        browser.screenshot(screenshots / f"{name}{suffix}.png")
                        if size is LAPTOP:
                            browser.screenshot(screenshots / f"{name}-full.png", full_page=True)
                        browser.screenshot_band(screenshots / f"{name}{suffix}-eq1.png", "div.math")
            except (RuntimeError, TimeoutError) as err:
                report.add("load", str(err))
            report.seconds = time.perf_counter() - started
            reports.append(report)
            log(format_report(report))
    finally:
        browser.close()
        server.shutdown()
    return reports


def format_report(report: PageReport) -> str:
    counts = ", ".join(f"{v} {k}" for k, v in report.counts.items())
    if report.weight:
        counts += f"; {report.weight_first_view / 1e6:.2f} MB first view, {report.weight / 1e6:.2f} MB in all"
    head = f"{'ok  ' if report.ok else 'FAIL'} {report.page} ({report.seconds:.1f} s; {counts})"
    lines = [head] + [f"     {check}: {problem}" for check, problems in report.problems.items() for problem in problems]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("html", type=Path, help="the built site, e.g. build/book/full/html")
    parser.add_argument("--screenshots", type=Path, default=None, help="folder for the screenshots")
    parser.add_argument("--chromium", default=None, help="the browser (default: chromium on PATH, or $CHROMIUM)")
    args = parser.parse_args(argv)
    if not (args.html / "index.html").exists():
        parser.error(f"no index.html in {args.html}: build the site first (softac book build)")
    chromium = find_chromium(args.chromium)
    if chromium is None:
        parser.error("no Chromium found: apt-get install -y chromium (or pass --chromium PATH)")
    started = time.perf_counter()
    reports = check_site(args.html, chromium, args.screenshots)
    failed = [r for r in reports if not r.ok]
    chapters = [r for r in reports if r.page.startswith("chapters/") and r.weight]
    if chapters:
        first = sorted(r.weight_first_view for r in chapters)
        whole = sorted(r.weight for r in chapters)
        print(f"page weight of the {len(chapters)} chapters (MB, uncached): first view {first[0] / 1e6:.2f}-"
              f"{first[-1] / 1e6:.2f} (median {first[len(first) // 2] / 1e6:.2f}), every image loaded "
              f"{whole[0] / 1e6:.2f}-{whole[-1] / 1e6:.2f} (median {whole[len(whole) // 2] / 1e6:.2f})")
    print(f"{len(reports) - len(failed)} passed, {len(failed)} failed "
          f"({len(reports)} pages in {time.perf_counter() - started:.0f} s)")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

// Two rules for mathematics wider than its column, run once MathJax has typeset the page and again on a resize.
// 1. A display a little wider than its column is set a size smaller until it fits: down to 90% of its size on a
//    laptop and 71% on a phone (under 600 px). One wider than that scrolls; the chapters break such displays into
//    aligned lines, and site/check.py fails any display that still scrolls.
// 2. An inline formula wider than the line it sits in (a long KL on a phone) is marked softac-wide: softac.css makes
//    it scroll inside the line instead of running past the column.
(function () {
  var PHONE = 600, SMALLEST_LAPTOP = 0.9, SMALLEST_PHONE = 0.71;

  function fitDisplays() {
    var smallest = window.innerWidth < PHONE ? SMALLEST_PHONE : SMALLEST_LAPTOP;
    document.querySelectorAll("article div.math").forEach(function (box) {
      box.style.fontSize = "";
      // MathJax sets its output in em, so the width scales with the font size (a scrollbar's going can change the
      // room: measured again, up to three times)
      var scale = 1;
      for (var i = 0; i < 3 && box.clientWidth > 0 && box.scrollWidth > box.clientWidth + 1 && scale > smallest; i++) {
        scale = Math.max(smallest, Math.floor(scale * (box.clientWidth / box.scrollWidth) * 1000) / 1000 - 0.002);
        box.style.fontSize = (100 * scale).toFixed(1) + "%";
      }
    });
  }

  function markWideInline() {
    document.querySelectorAll('article mjx-container:not([display="true"])').forEach(function (m) {
      m.classList.remove("softac-wide");
      var block = m.parentElement && m.parentElement.closest("p, li, td, th, dd, dt, div");
      if (block && m.getBoundingClientRect().width > block.clientWidth + 1) m.classList.add("softac-wide");
    });
  }

  function fit() {
    fitDisplays();
    markWideInline();
  }
  window.softacFit = fit;  // site/check.py calls it after each resize, so it measures what a reader sees
  var pending = null;
  window.addEventListener("resize", function () { clearTimeout(pending); pending = setTimeout(fit, 150); });
  window.addEventListener("load", function () {
    if (window.MathJax && MathJax.startup && MathJax.startup.promise) MathJax.startup.promise.then(fit);
  });
})();

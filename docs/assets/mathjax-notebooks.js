// Notebook pages (mkdocs-jupyter) write their formulas as $...$ and $$...$$, which MathJax 3 does not
// read by default; the other pages use arithmatex's \( \) and \[ \], and keep MathJax's defaults (a "$"
// in a shell prompt stays a dollar). Loaded before assets/mathjax/tex-svg.js, at the end of the page.
if (document.querySelector(".jupyter-wrapper") !== null) {
  window.MathJax = {
    tex: {
      inlineMath: [["$", "$"], ["\\(", "\\)"]],
      displayMath: [["$$", "$$"], ["\\[", "\\]"]],
      processEscapes: true,
    },
  };
}

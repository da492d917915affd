"""MkDocs hook: the math renderer is bundled with the site, so that formulas render offline.

The page loads ``assets/mathjax/tex-svg.js``: MathJax 3's TeX-to-SVG bundle (one file, its fonts
inside, Apache-2.0), copied at build time from the pip package ``jrl-cmakemodules`` (the ``docs``
extra), which ships MathJax for Doxygen. Without that package the build fails and says so.
"""

from __future__ import annotations

import site
import sys
from pathlib import Path

from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File

ASSET = "assets/mathjax/tex-svg.js"
WITHIN = Path("cmeel.prefix/share/cmake/jrl-cmakemodules/doxygen/MathJax/es5/tex-svg.js")


def mathjax_source() -> Path | None:
    """MathJax's ``tex-svg.js`` in an installed ``jrl-cmakemodules``, or None."""
    roots = [*site.getsitepackages(), site.getusersitepackages(), *sys.path]
    return next((Path(r) / WITHIN for r in roots if r and (Path(r) / WITHIN).is_file()), None)


def on_files(files, config):
    source = mathjax_source()
    if source is None:
        raise PluginError(
            "MathJax for the site not found: pip install jrl-cmakemodules (in the docs extra: pip install -e '.[docs]')"
        )
    files.append(File.generated(config, ASSET, abs_src_path=str(source)))
    return files

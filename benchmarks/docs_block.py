"""The benchmarks' figures in the docs: a text block between two markers, rewritten by a benchmark's ``--docs``."""

from __future__ import annotations

import re
from pathlib import Path


def write_block(doc: Path, name: str, lines: list[str]) -> None:
    """Replace the text between the ``<!-- NAME: begin ... -->`` and ``<!-- NAME: end -->`` markers of ``doc``.

    Args:
        doc: the markdown page.
        name: the benchmark's name, as in its markers (e.g. ``bench_evaluate``).
        lines: the printed lines, written as a ``text`` block.
    """
    begin = f"<!-- {name}: begin (written by benchmarks/{name}.py --docs) -->"
    end = f"<!-- {name}: end -->"
    text = doc.read_text()
    block = "\n".join([begin, "", "```text", *lines, "```", "", end])
    pattern = re.escape(begin) + ".*?" + re.escape(end)
    if not re.search(pattern, text, flags=re.S):
        raise SystemExit(f"{doc}: no {name} markers")
    doc.write_text(re.sub(pattern, lambda _: block, text, flags=re.S))

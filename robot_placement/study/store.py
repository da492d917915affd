"""A study's files: one item file per finished item, results.csv and index.html rebuilt from them."""

from __future__ import annotations

import csv
import html
import io
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

from ..files import write_atomic
from .spec import COLUMNS, Item


def _read_item(path: Path, key: str) -> dict | None:
    """The row of an item file, or None when it is missing or not a complete item file of ``key``."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("key") != key or not isinstance(data.get("row"), dict):
        return None
    row = data["row"]
    if set(row) != set(COLUMNS):
        return None
    if data.get("report"):
        row = {**row, "_report": data["report"]}
    return row


def _write_item(out: Path, item: Item, row: dict, page: str | None) -> dict:
    report = None
    if page is not None:
        report = f"items/{item.key}.html"
        write_atomic(out / report, page)
    clean = {k: row[k] for k in COLUMNS}
    write_atomic(out / "items" / f"{item.key}.json", json.dumps({"key": item.key, "row": clean, "report": report}))
    return {**clean, "_report": report} if report else clean


def _csv_value(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def results_csv(rows: Sequence[Mapping]) -> str:
    """The text of ``results.csv``: a header of :data:`COLUMNS`, one line per row (floats in full)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for r in rows:
        w.writerow([_csv_value(r.get(c)) for c in COLUMNS])
    return buf.getvalue()


def _fmt(v, nd: int) -> str:
    return "" if v is None else f"{v:.{nd}f}"


def _count(n: int, noun: str) -> str:
    """``1 task``, ``2 tasks``."""
    return f"{n} {noun}{'' if n == 1 else 's'}"


def index_html(rows: Sequence[Mapping], title: str = "placement study") -> str:
    """A self-contained page: per task, the items sorted by time, the fastest highlighted."""
    tasks: dict[str, list[Mapping]] = {}
    for r in rows:
        tasks.setdefault(r["task"], []).append(r)
    n_ok = sum(r["status"] == "ok" for r in rows)
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>",
        "body{font-family:system-ui,sans-serif;margin:2em;color:#222}table{border-collapse:collapse;margin:0 0 2em}"
        "th,td{padding:3px 8px;border-bottom:1px solid #ddd;text-align:right;font-variant-numeric:tabular-nums}"
        "th{background:#f4f4f4}td.l,th.l{text-align:left}td{white-space:nowrap}tr.best td{background:#e3f4e1;"
        "font-weight:600}tr.error td{color:#999}td.err{color:#a00;text-align:left;white-space:normal;"
        "min-width:20em;max-width:40em;overflow-wrap:anywhere}"
        ".muted{color:#777}",
        "</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        f"<p class='muted'>{_count(len(rows), 'item')} over {_count(len(tasks), 'task')}: {n_ok} ok, "
        f"{len(rows) - n_ok} error. "
        "Per task the items are sorted by task time; the fastest is highlighted. Base in mm and deg.</p>",
    ]
    head = ["robot", "mount", "method", "time [s]", "initial [s]", "gain %", "x", "y", "z", "w", "p", "r", "branch",
            "evals", "wall [s]", "error"]  # fmt: skip
    for task, group in tasks.items():
        group = sorted(group, key=lambda r: (r["status"] != "ok", r["time_s"] if r["time_s"] is not None else 0.0))
        parts.append(f"<h2>{html.escape(task)}</h2><table><tr>")
        parts += [f"<th class='{'l' if h in ('robot', 'mount', 'method', 'branch', 'error') else ''}'>{h}</th>"
                  for h in head]  # fmt: skip
        parts.append("</tr>")
        for i, r in enumerate(group):
            cls = "best" if i == 0 and r["status"] == "ok" else ("error" if r["status"] != "ok" else "")
            method = html.escape(str(r["method"]))
            if r.get("_report"):
                method = f"<a href='{html.escape(r['_report'])}'>{method}</a>"
            cells = [
                f"<td class='l'>{html.escape(str(r['robot']))}</td>",
                f"<td class='l'>{html.escape(str(r['mount']))}</td>",
                f"<td class='l'>{method}</td>",
                f"<td>{_fmt(r['time_s'], 4)}</td>",
                f"<td>{_fmt(r['initial_time_s'], 4)}</td>",
                f"<td>{_fmt(r['gain_pct'], 1)}</td>",
            ]
            cells += [f"<td>{_fmt(r[c], 1)}</td>" for c in ("x_mm", "y_mm", "z_mm", "w_deg", "p_deg", "r_deg")]
            cells += [
                f"<td class='l'>{html.escape(str(r['branch'] or ''))}</td>",
                f"<td>{'' if r['evaluations'] is None else r['evaluations']}</td>",
                f"<td>{_fmt(r['wall_s'], 2)}</td>",
                f"<td class='err'>{html.escape(str(r['error'] or ''))}</td>",
            ]
            parts.append(f"<tr class='{cls}'>{''.join(cells)}</tr>")
        parts.append("</table>")
    parts.append("</body></html>")
    return "\n".join(parts)

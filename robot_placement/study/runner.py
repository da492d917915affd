"""Running a study: on a LocalCluster or a scheduler, resuming from the item files."""

from __future__ import annotations

import sys
import time
import uuid
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path

from ..exceptions import TaskError, one_line
from ..files import write_atomic
from ..parallel import local_client
from .item import _row, run_item
from .spec import COLUMNS, Study, load_study
from .store import _read_item, _write_item, index_html, results_csv


@dataclass(frozen=True)
class StudyResult:
    """Outcome of :func:`run`.

    Attributes:
        rows: one dict per item in study order (task, robot, mount, method), keys :data:`COLUMNS`
            (mm, deg, s; None where a value does not apply).
        out: the output folder, or None.
        done: items with status ``ok``.
        error: items with status ``error``.
        skipped: items found done in ``out`` and not computed again.
        computed: items computed in this run.
        wall_s: wall time of the run [s].
    """

    rows: list[dict] = field(default_factory=list)
    out: Path | None = None
    done: int = 0
    error: int = 0
    skipped: int = 0
    computed: int = 0
    wall_s: float = 0.0

    @property
    def dataframe(self):
        """The rows as a ``pandas.DataFrame`` (columns :data:`COLUMNS`); ImportError without pandas."""
        import pandas as pd

        return pd.DataFrame(self.rows, columns=list(COLUMNS))


def _killed_message(e: BaseException) -> str:
    import dask

    allowed = dask.config.get("distributed.scheduler.allowed-failures", 3)
    return one_line(
        f"the item's worker died {allowed + 1} times ({type(e).__name__}; distributed.scheduler.allowed-failures "
        f"= {allowed}): it may exhaust a worker's memory or crash it; run it alone with robot-placement optimize",
        limit=None,
    )


def run(
    study_or_path,
    client=None,
    out: str | Path | None = None,
    *,
    workers: int | None = None,
    progress: bool | None = None,
    on_item=None,
) -> StudyResult:
    """Run a study: every item on Dask, results in ``out``.

    Long on purpose: the cluster, the resume from item files and the final files are one transaction.

    Args:
        study_or_path: a :class:`Study` or the path of a study file.
        client: a ``distributed.Client``; None starts a ``LocalCluster`` of ``workers`` processes
            (one thread each) for the run and closes it afterwards (none when nothing is left to do).
        out: output folder (created): ``items/<key>.json``, ``results.csv``, ``index.html``; items
            with a file there are not computed again. None: nothing is written and all are computed.
        workers: worker processes of the local cluster; None for the cores.
        progress: a tqdm bar on stderr (items done / total and the estimate); None on a terminal.
        on_item: called with each row as it completes (in this process), or None.

    Returns:
        a :class:`StudyResult`.

    Raises:
        TaskError: a bad study file or output folder (items that fail are rows, not errors).
    """
    t0 = time.perf_counter()
    study = study_or_path if isinstance(study_or_path, Study) else load_study(study_or_path)
    items = study.items()
    rows: dict[str, dict] = {}
    out_dir = None
    if out is not None:
        out_dir = Path(out)
        try:
            (out_dir / "items").mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise TaskError(
                f"cannot create the output folder {out_dir}: {e.strerror or e}; give a writable --out"
            ) from None
        for it in items:
            row = _read_item(out_dir / "items" / f"{it.key}.json", it.key)
            if row is not None:
                rows[it.key] = row
    skipped = len(rows)
    todo = [it for it in items if it.key not in rows]
    computed = 0
    try:
        if todo:
            context = nullcontext(client) if client is not None else local_client(workers or 0)
            with context as c:
                computed = _compute(c, todo, rows, out_dir, len(items), skipped, progress, on_item)
    finally:
        ordered = [rows[it.key] for it in items if it.key in rows]
        if out_dir is not None:
            public = [{k: r[k] for k in COLUMNS} for r in ordered]
            write_atomic(out_dir / "results.csv", results_csv(public))
            write_atomic(out_dir / "index.html", index_html(ordered, study.name or "placement study"))
    clean = [{k: r[k] for k in COLUMNS} for r in ordered]
    return StudyResult(
        rows=clean,
        out=out_dir,
        done=sum(r["status"] == "ok" for r in clean),
        error=sum(r["status"] != "ok" for r in clean),
        skipped=skipped,
        computed=computed,
        wall_s=time.perf_counter() - t0,
    )


def _compute(client, todo, rows, out_dir, total, skipped, progress, on_item) -> int:
    """Submit the items, collect them as they complete (each written at once); returns how many completed."""
    from distributed import KilledWorker, as_completed

    run_id = uuid.uuid4().hex[:8]
    futures = [client.submit(run_item, it, key=f"placement-{it.key}-{run_id}", retries=0) for it in todo]
    by_key = {f.key: it for f, it in zip(futures, todo, strict=True)}
    show = sys.stderr.isatty() if progress is None else progress
    bar = None
    if show:
        from tqdm import tqdm

        bar = tqdm(total=total, initial=skipped, desc="study", unit="item", file=sys.stderr, dynamic_ncols=True)
    n = 0
    try:
        for f in as_completed(futures):
            it = by_key[f.key]
            try:
                row, page = f.result()
            except KilledWorker as e:
                row, page = _row(it, status="error", error=_killed_message(e)), None
            if out_dir is not None:
                row = _write_item(out_dir, it, row, page)
            rows[it.key] = row
            n += 1
            f.release()
            if bar is not None:
                bar.update(1)
            if on_item is not None:
                on_item({k: row[k] for k in COLUMNS})
    finally:
        if bar is not None:
            bar.close()
        client.cancel(futures)
    return n


def run_cli(study: str, out: str, workers: int | None = None, scheduler: str | None = None) -> int:
    """``robot-placement study STUDY.yaml --out DIR [--workers N] [--scheduler ADDRESS]``; returns 0.

    Raises:
        TaskError: a bad study file, output folder, worker count or scheduler address.
    """
    spec = load_study(study)  # a bad file fails before any cluster starts
    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise TaskError(f"--workers {workers} must be >= 1 worker processes; leave it out for one per core")
    if scheduler is not None:
        with local_client(workers, scheduler) as client:  # both given: an error
            result = run(spec, client=client, out=out)
    else:
        result = run(spec, out=out, workers=workers)
    print(
        f"wrote {Path(out) / 'results.csv'} and {Path(out) / 'index.html'}: {len(result.rows)} "
        f"item{'' if len(result.rows) == 1 else 's'}, "
        f"{result.done} ok, {result.error} error, {result.skipped} already done, {result.computed} computed "
        f"in {result.wall_s:.1f} s"
    )
    return 0

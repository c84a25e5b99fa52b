"""Sweeps: D* for many (t, T, N), stored in SQLite, resumable, parallel through dask.

Every (t, T, N) is a task whose D* search runs as in ``beadchain dstar`` (one
process, one LAMMPS instance, OMP_NUM_THREADS=1).  Tasks go to a
dask.distributed cluster: a LocalCluster with one single-threaded worker
process per core by default, or an existing scheduler (``tcp://HOST:PORT``,
e.g. started by dask-jobqueue on SLURM).  Parallelism is across tasks; inside a
task the search runs its distances one after the other, so the workers are
never oversubscribed.

The database holds one row per finished task, written in one transaction when
the task finishes (WAL journal, so a kill -9 at any moment loses no finished
row and leaves no half-written one, and two sweeps may write one file at
once).  Rerunning the same command skips the finished tasks.
"""
from __future__ import annotations

import csv
import datetime as _dt
import json
import math
import os
import sqlite3
import time
from dataclasses import asdict
from typing import Iterable, List, Optional, Sequence

import numpy as np

from ..errors import BeadchainError, ParameterError
from ..model.scene import Protocol, Scene

# t and T are stored as t_thin and t_thick: SQL column names ignore case
SCHEMA = """
CREATE TABLE IF NOT EXISTS results (
    task_key TEXT PRIMARY KEY,
    t_thin REAL NOT NULL, t_thick REAL NOT NULL, N INTEGER NOT NULL, Ec REAL NOT NULL, tol REAL NOT NULL,
    protocol TEXT NOT NULL,
    status TEXT NOT NULL,            -- 'ok', or 'no-dstar' with the reason in message
    message TEXT,
    dstar REAL, lo REAL, hi REAL, err REAL,
    outcome_lo TEXT, outcome_hi TEXT, eps_snap_lo REAL, eps_snap_hi REAL,
    eps_contact_lo REAL, eps_contact_hi REAL, eps_b_thick REAL, clean INTEGER,
    runs INTEGER, wall_s REAL,
    beadchain_version TEXT, lammps_version TEXT, finished_at TEXT,
    final_protocol TEXT              -- JSON: the settings the search ended on (after refinement)
)
"""
COLUMNS = ["task_key", "t_thin", "t_thick", "N", "Ec", "tol", "protocol", "status", "message", "dstar", "lo", "hi", "err",
           "outcome_lo", "outcome_hi", "eps_snap_lo", "eps_snap_hi", "eps_contact_lo", "eps_contact_hi",
           "eps_b_thick", "clean", "runs", "wall_s", "beadchain_version",
           "lammps_version", "finished_at", "final_protocol"]
# columns added after the first release: a database without them is upgraded on opening
ADDED_COLUMNS = {"final_protocol": "TEXT"}


def _sqlite_error(path, exc) -> BeadchainError:
    return ParameterError("db", str(path), f"is not a usable SQLite database ({exc})")


def check_database(path) -> None:
    """Refuse, before any work, a --db that is not a beadchain results database.

    A missing file is fine (it is created); an existing one must be SQLite, and either empty
    or holding a ``results`` table with exactly this schema's columns.  Nothing is written.
    """
    from pathlib import Path

    path = Path(path)
    if path.is_symlink():
        raise ParameterError("db", str(path), "is a symbolic link; give the database file itself")
    if path.is_dir():
        raise ParameterError("db", str(path), "is a folder; give a database file")
    if not path.exists():
        if not path.parent.exists() or not os.access(path.parent if str(path.parent) else ".", os.W_OK):
            raise ParameterError("db", str(path), "cannot be created: its folder does not exist or is not writable")
        return
    from ..files import check_regular

    check_regular(path, "db", limit=1 << 40)  # (a FIFO or a device is refused, never opened by SQLite)
    if path.stat().st_size == 0:
        return
    with open(path, "rb") as fh:
        if fh.read(16) != b"SQLite format 3\x00":
            raise ParameterError("db", str(path), "is not an SQLite database")
    try:
        conn = _read_only(path)
        try:
            tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
            if tables and "results" not in tables:
                raise ParameterError("db", str(path), f"holds other tables ({', '.join(sorted(tables))}), not beadchain results")
            if "results" in tables:
                cols = [r[1] for r in conn.execute("PRAGMA table_info(results)")]
                if sorted(cols) != sorted(COLUMNS) and sorted(cols + [c for c in ADDED_COLUMNS if c not in cols]) != sorted(COLUMNS):
                    raise ParameterError("db", str(path), "has a results table of another schema (columns "
                                         f"{', '.join(cols[:6])}{', ...' if len(cols) > 6 else ''})")
        finally:
            conn.close()
    except sqlite3.Error as exc:
        raise _sqlite_error(path, exc) from None


def _read_only(path) -> sqlite3.Connection:
    """An SQLite connection that cannot write: the path quoted into its ``file:`` URI (a ``#`` or
    ``?`` in a name would otherwise cut it and open another file)."""
    from urllib.parse import quote

    return sqlite3.connect(f"file:{quote(os.path.abspath(str(path)))}?mode=ro", uri=True)


def connect(path, timeout: float = 120.0) -> sqlite3.Connection:
    check_database(path)
    try:
        conn = sqlite3.connect(str(path), timeout=timeout, isolation_level=None)
    except sqlite3.Error as exc:
        raise _sqlite_error(path, exc) from None
    conn.execute(f"PRAGMA busy_timeout={int(timeout * 1000)}")
    # switching a new file to WAL does not wait on SQLite's busy handler: when two processes
    # open a new database at once, one gets "database is locked" at once (measured: 1 in 80
    # openings).  Retry it, with the schema, until the timeout.
    deadline = time.monotonic() + timeout
    delay = 0.01
    while True:
        try:
            conn.execute("PRAGMA journal_mode=WAL")
            conn.execute(SCHEMA)
            have = {r[1] for r in conn.execute("PRAGMA table_info(results)")}
            for name, kind in ADDED_COLUMNS.items():
                if name not in have:
                    conn.execute(f"ALTER TABLE results ADD COLUMN {name} {kind}")
            break
        except sqlite3.OperationalError as exc:
            if "locked" not in str(exc) and "busy" not in str(exc) or time.monotonic() > deadline:
                conn.close()
                raise _sqlite_error(path, exc) from None
            time.sleep(delay)
            delay = min(2 * delay, 0.5)
        except sqlite3.Error as exc:
            conn.close()
            raise _sqlite_error(path, exc) from None
    conn.execute("PRAGMA synchronous=FULL")
    return conn


def task_key(t: float, T: float, N: int, Ec: float, tol: float, protocol: Protocol) -> str:
    return json.dumps(dict(t=float(t), T=float(T), N=int(N), Ec=float(Ec), tol=float(tol),
                           protocol=asdict(protocol)), sort_keys=True)


def finished_keys(conn: sqlite3.Connection) -> set:
    return {r[0] for r in conn.execute("SELECT task_key FROM results")}


def write_row(conn: sqlite3.Connection, row: dict) -> bool:
    """Insert one finished task atomically; False if it was there already."""
    row = dict(row, t_thin=row["t"], t_thick=row["T"])
    vals = [row.get(c) for c in COLUMNS]
    conn.execute("BEGIN IMMEDIATE")
    try:
        cur = conn.execute(f"INSERT OR IGNORE INTO results ({', '.join(COLUMNS)}) VALUES ({', '.join('?' * len(COLUMNS))})", vals)
        conn.execute("COMMIT")
    except BaseException:
        conn.execute("ROLLBACK")
        raise
    return cur.rowcount == 1


def read_rows(path) -> List[dict]:
    """Every task of a sweep database, read without writing to it (a read-only file is fine; a
    missing or empty one, or one without results yet, has no rows and stays as it is)."""
    from pathlib import Path

    check_database(path)
    if not Path(path).exists() or Path(path).stat().st_size == 0:
        return []
    try:
        conn = _read_only(path)
        tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    except sqlite3.Error as exc:
        raise _sqlite_error(path, exc) from None
    if "results" not in tables:
        conn.close()
        return []
    try:
        cur = conn.execute("SELECT * FROM results")
        names = [d[0] for d in cur.description]
        rows = [dict(zip(names, r)) for r in cur.fetchall()]
        for r in rows:
            r["t"], r["T"] = r.pop("t_thin"), r.pop("t_thick")
            for name in ADDED_COLUMNS:  # an older database, read as it is (a sweep adds them)
                r.setdefault(name, None)
            _check_row(path, r)
        return rows
    except sqlite3.Error as exc:
        raise _sqlite_error(path, exc) from None
    finally:
        conn.close()


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _check_row(path, r: dict) -> None:
    """A row as a sweep writes it: positive thicknesses t < T, an integer N >= 2, and, where it is
    marked ok, a finite D* and err (else the database was edited or damaged: refused, not fitted)."""
    where = f"the row N={r.get('N')!r}, t={r.get('t')!r}, T={r.get('T')!r}"
    if not (_number(r.get("t")) and _number(r.get("T")) and 0 < r["t"] < r["T"]) or not (
            isinstance(r.get("N"), int) and r["N"] >= 2):
        raise ParameterError("db", str(path), f"{where} is not a pair of beams (0 < t < T, N >= 2): an edited or "
                             "damaged database")
    err = r.get("err")
    if r.get("status") == "ok" and not (_number(r.get("dstar")) and r["dstar"] > 0
                                        and (err is None or _number(err) and err >= 0)):
        raise ParameterError("db", str(path), f"{where} is marked ok, but its dstar {r.get('dstar')!r} or err "
                             f"{r.get('err')!r} is not a finite number: an edited or damaged database")


# ----------------------------------------------------------------------------
# tasks
# ----------------------------------------------------------------------------

GRID_COUNT_MAX = 1000  # values per thickness in a --grid (a million pairs at most: far beyond any sweep)


def parse_grid(spec: str, max_sum: Optional[float] = None) -> List[tuple]:
    """'t=0.01:0.05:5,T=0.03:0.1:5' -> pairs (t, T) with t < T (and t + T < max_sum)."""
    parts = {}
    for item in spec.split(","):
        name, _, rng = item.partition("=")
        name = name.strip()
        if name not in ("t", "T") or not rng:
            raise ParameterError("grid", spec, "must look like t=START:STOP:COUNT,T=START:STOP:COUNT")
        bits = rng.split(":")
        try:
            if len(bits) == 3:
                count = int(bits[2])
                lo, hi = float(bits[0]), float(bits[1])
            else:
                vals = np.array([float(b) for b in rng.split(";")])
        except ValueError:
            raise ParameterError("grid", spec, "ranges are START:STOP:COUNT (or values separated by ';')") from None
        if len(bits) == 3:
            if not 1 <= count <= GRID_COUNT_MAX:
                raise ParameterError("grid", spec, f"COUNT of {name} must be in [1, {GRID_COUNT_MAX}]")
            vals = np.linspace(lo, hi, count)
        if not np.all(np.isfinite(vals)) or len(vals) > GRID_COUNT_MAX:
            raise ParameterError("grid", spec, f"values of {name} must be finite numbers, at most {GRID_COUNT_MAX}")
        parts[name] = vals
    if set(parts) != {"t", "T"}:
        raise ParameterError("grid", spec, "needs both t= and T=")
    pairs = [(float(a), float(b)) for a in parts["t"] for b in parts["T"] if a < b]
    if max_sum is not None:
        pairs = [p for p in pairs if p[0] + p[1] < max_sum]
    return pairs


def read_pairs(path) -> List[tuple]:
    """(t, T) pairs from a CSV file with columns t and T; a duplicate pair is kept once."""
    import io

    from ..files import read_text

    text = read_text(path, "pairs")  # a regular file, below the size limit, a byte-order mark dropped
    try:
        rows = list(csv.DictReader(io.StringIO(text, newline="")))
    except csv.Error as exc:
        raise ParameterError("pairs", str(path), f"cannot be read as CSV ({exc})") from None
    if not rows or not {"t", "T"} <= set(rows[0]):
        raise ParameterError("pairs", str(path), "must be a CSV file with columns t and T and at least one row")
    pairs = []
    for line, r in enumerate(rows, start=2):
        try:
            pair = (float(r["t"]), float(r["T"]))
        except (TypeError, ValueError):
            raise ParameterError("pairs", str(path), f"line {line}: t and T must be numbers, got {r.get('t')!r}, "
                                 f"{r.get('T')!r}") from None
        if pair not in pairs:
            pairs.append(pair)
    return pairs


def run_task(task: dict) -> dict:
    """One D* search; runs in a dask worker process.  Returns the database row."""
    os.environ["OMP_NUM_THREADS"] = "1"
    from .._version import __version__
    from ..engine.lammps import lammps_version
    from ..search.dstar import Pair, find_dstar

    protocol = Protocol(**task["protocol"])
    row = dict(task_key=task["key"], t=task["t"], T=task["T"], N=task["N"], Ec=task["Ec"], tol=task["tol"],
               protocol=json.dumps(task["protocol"], sort_keys=True), beadchain_version=__version__,
               lammps_version=lammps_version())
    start = time.perf_counter()
    try:
        search_workers = int(task.get("search_workers", 1))
        res = find_dstar(Pair(task["t"], task["T"], task["N"], task["Ec"]), tol=task["tol"], protocol=protocol,
                         workers=search_workers, cache=task.get("cache"))
        if res.status != "converged":
            raise BeadchainError(f"D* {res.dstar:.6g} +- {res.err:.2g} is {res.status}: {res.err_note}")
        row.update(status="ok", dstar=res.dstar, lo=res.lo, hi=res.hi, err=res.err,
                   outcome_lo=res.lo_run["outcome"], outcome_hi=res.hi_run["outcome"],
                   eps_snap_lo=res.lo_run.get("eps_snap"), eps_snap_hi=res.hi_run.get("eps_snap"),
                   eps_contact_lo=res.lo_run.get("eps_contact"), eps_contact_hi=res.hi_run.get("eps_contact"),
                   eps_b_thick=res.eps_b_thick, clean=int(res.clean), runs=len(res.runs), wall_s=res.wall_s,
                   final_protocol=json.dumps(res.protocol, sort_keys=True))
        if search_workers > 1:
            row["message"] = f"searched with {search_workers} workers"
    except BeadchainError as exc:  # reported, never turned into a number
        row.update(status="no-dstar", message=str(exc), wall_s=time.perf_counter() - start)
    row["finished_at"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    return row


def make_tasks(pairs: Iterable[tuple], Ns: Sequence[int], tol: float, protocol: Protocol, Ec: float,
               cache: Optional[str], first_rate_by_regime: bool = False) -> List[dict]:
    """One task per (t, T) and N.  ``first_rate_by_regime``: each task starts from
    ``first_settings(t, T, N, protocol)`` (the rate the search starts at where it was measured
    to hold, :mod:`beadchain.search.start`), as ``beadchain dstar`` does without a rate."""
    from ..search.bisect import check_tol
    from ..search.start import first_settings

    tasks = []
    for N in Ns:
        for t, T in pairs:
            p = first_settings(t, T, N, protocol) if first_rate_by_regime else protocol
            Scene(t=t, T=T, N=N, D=t + T, Ec=Ec, protocol=p)  # validate before anything runs
            check_tol(tol, 0.5 * (t + T))
            tasks.append(dict(key=task_key(t, T, N, Ec, tol, p), t=t, T=T, N=N, Ec=Ec, tol=tol,
                              protocol=asdict(p), cache=cache))
    return tasks


SCHEDULER_TIMEOUT = "10s"  # how long --scheduler is tried before it counts as unreachable


def expected_order(task: dict) -> tuple:
    """A task's place in the queue: the largest N first, then the largest T/t (the longest searches
    first, as measured over the paper sweep; the order of equal keys is kept)."""
    return (-int(task["N"]), -float(task["T"]) / float(task["t"]))


def run_sweep(tasks: List[dict], db, workers: Optional[int] = None, scheduler: Optional[str] = None,
              progress: bool = True, search_workers: int = 1) -> dict:
    """Run the unfinished tasks on dask, writing each finished one to the database.

    search_workers > 1 runs them instead one after another in this process, each search with that
    many workers (distances at once): for a few long tasks, fewer than the cores."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ParameterError("workers", workers, "must be an integer >= 1 (default: one per core)")
    if isinstance(search_workers, bool) or not isinstance(search_workers, int) or search_workers < 1:
        raise ParameterError("search_workers", search_workers, "must be an integer >= 1")
    conn = connect(db)
    done = finished_keys(conn)
    # the longest first (the largest N, then the most unequal beams: the searches measured longest,
    # docs/performance.md), so that no long search is left running alone at the end
    todo = sorted((t for t in tasks if t["key"] not in done), key=expected_order)
    summary = dict(total=len(tasks), skipped=len(tasks) - len(todo), finished=0, failed=0)
    if not todo:
        conn.close()
        return summary

    def record(row):
        write_row(conn, row)
        summary["finished"] += 1
        summary["failed"] += row["status"] != "ok"

    if search_workers > 1:
        start = time.perf_counter()
        try:
            for task in todo:
                record(run_task(dict(task, search_workers=search_workers)))
        finally:
            conn.close()
        summary["wall_s"] = time.perf_counter() - start
        return summary
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler:
        try:
            client = Client(scheduler, timeout=SCHEDULER_TIMEOUT)
        except Exception as exc:  # dask raises OSError, TimeoutError or ValueError for a bad address
            conn.close()
            raise ParameterError("scheduler", scheduler, f"no dask scheduler reachable there ({type(exc).__name__}: "
                                 f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
    else:
        cores = os.cpu_count() or 1
        n = min(workers or cores, cores)
        if workers and workers > cores:
            import sys

            print(f"note: --workers {workers} is more than this machine's {cores} cores; using {cores}", file=sys.stderr)
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               env={"OMP_NUM_THREADS": "1"})
        client = Client(cluster)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), unit="task", desc="sweep", file=__import__("sys").stderr)
    start = time.perf_counter()
    try:
        futures = [client.submit(run_task, t, key=f"beadchain-{i}-{hash(t['key']) & 0xffffffff:x}", pure=False)
                   for i, t in enumerate(todo)]
        for fut in as_completed(futures):
            record(fut.result())
            if bar is not None:
                running = sum(1 for f in futures if f.status == "pending")
                bar.set_postfix_str(f"running/queued {running}")
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        client.close()
        if cluster is not None:
            cluster.close()
        conn.close()
    summary["wall_s"] = time.perf_counter() - start
    return summary


# ----------------------------------------------------------------------------
# the lambda fit
# ----------------------------------------------------------------------------

RATIO_BANDS = ((1.0, 1.55), (1.55, 2.0), (2.0, 4.5), (4.5, math.inf))  # T/t bands of `fit`: [min, max)


def fit_lambda(sums, dstars, errs=None) -> dict:
    """Least squares through the origin, D* = lambda (t + T), weighted by 1/err^2 where every
    D* has its measured err (unweighted otherwise).

    ``se`` is the standard error of lambda from the weighted residuals (the scatter about the
    line, so a lambda that varies with T/t shows up in it); ``se_measured`` the one the errs
    alone give; ``chi2_red`` the reduced chi^2 (much above 1: the line does not describe
    the D* within their errors)."""
    s = np.asarray(sums, dtype=float)
    d = np.asarray(dstars, dtype=float)
    n = len(s)
    if n < 2:
        raise BeadchainError(f"a lambda fit needs at least 2 points below the cut, got {n}")
    e = None if errs is None else np.asarray([np.nan if x is None else x for x in errs], dtype=float)
    weighted = e is not None and bool(np.all(np.isfinite(e) & (e > 0)))
    w = 1.0 / e**2 if weighted else np.ones(n)
    lam = float(np.sum(w * s * d) / np.sum(w * s * s))
    resid = d - lam * s
    chi2 = float(np.sum(w * resid**2) / (n - 1))
    se = float(np.sqrt(chi2 / np.sum(w * s * s)))
    ratios = d / s
    out = {"lambda": lam, "se": se, "n": n, "weighted": weighted, "scatter": float(np.std(ratios, ddof=1)),
           "rms_resid": float(np.sqrt(np.mean(resid**2)))}
    if weighted:
        out.update(se_measured=float(1.0 / np.sqrt(np.sum(w * s * s))), chi2_red=chi2)
    return out


def fit_by_ratio(rows: Sequence[dict], bands=RATIO_BANDS) -> List[dict]:
    """lambda per T/t band (bands with 2 or more D*), each {ratio_min, ratio_max, lambda, se, n}."""
    out = []
    for lo, hi in bands:
        sel = [r for r in rows if lo <= r["T"] / r["t"] < hi]
        if len(sel) >= 2:
            f = fit_lambda([r["t"] + r["T"] for r in sel], [r["dstar"] for r in sel], [r.get("err") for r in sel])
            out.append(dict(ratio_min=lo, ratio_max=None if math.isinf(hi) else hi, **{k: f[k] for k in ("lambda", "se", "n")},
                            ratio_lo=min(r["T"] / r["t"] for r in sel), ratio_hi=max(r["T"] / r["t"] for r in sel)))
    return out


def fit_db(db, max_sum: float = 0.15, include_unclean: bool = False) -> dict:
    """lambda_N per N over t + T < max_sum, weighted by each D*'s err, overall and per T/t band
    (``by_ratio``); by default over clean D* only (see DstarResult.clean)."""
    return fit_rows(read_rows(db), max_sum, include_unclean, source=db)


def fit_rows(rows: Sequence[dict], max_sum: float = 0.15, include_unclean: bool = False, source="the rows") -> dict:
    """:func:`fit_db` over rows already read (``read_rows``), e.g. a subset of N."""
    rows = [r for r in rows if r["status"] == "ok"]
    if not rows:
        raise BeadchainError(f"no finished task with a D* in {source}")
    out = {}
    for N in sorted({r["N"] for r in rows}):
        below = [r for r in rows if r["N"] == N and r["t"] + r["T"] < max_sum]
        sel = below if include_unclean else [r for r in below if r.get("clean", 1)]
        if len(sel) >= 2:
            out[N] = fit_lambda([r["t"] + r["T"] for r in sel], [r["dstar"] for r in sel], [r.get("err") for r in sel])
            out[N]["excluded_unclean"] = len(below) - len(sel)
            out[N]["by_ratio"] = fit_by_ratio(sel)
    if not out:
        counts = ", ".join(f"N = {N}: {sum(1 for r in rows if r['N'] == N and r['t'] + r['T'] < max_sum)}"
                           for N in sorted({r["N"] for r in rows}))
        raise BeadchainError(f"no N has the 2 or more D* below t + T = {max_sum} that a lambda fit needs ({counts})")
    return out


EXPORT_COLUMNS = ["N", "t", "T", "dstar", "err", "lambda", "lo", "hi", "status", "clean", "eps_contact_lo",
                  "eps_contact_hi", "eps_snap_lo", "eps_snap_hi", "eps_b_thick", "runs", "wall_s", "tol", "Ec",
                  "protocol", "message", "beadchain_version", "lammps_version", "finished_at", "final_protocol"]


def with_lambda(row: dict) -> dict:
    """A database row with its lambda = D*/(t + T) (None without a D*)."""
    return dict(row, **{"lambda": row["dstar"] / (row["t"] + row["T"]) if row.get("dstar") is not None else None})


def export_csv(db, path) -> int:
    """Every task of a sweep database as CSV (columns N,t,T,dstar,err first); returns the rows
    written."""
    return write_csv(read_rows(db), path, inputs=[db])


def _is_export(path) -> bool:
    """A CSV this package exported (its header), or an empty file."""
    from ..files import begins_with

    return begins_with(path, ",".join(EXPORT_COLUMNS[:5]).encode())


def write_csv(rows: Sequence[dict], path, inputs=()) -> int:
    """Rows of a sweep database (:func:`read_rows`) as CSV, sorted by N, t, T; returns the rows
    written."""
    import csv

    from ..files import atomic, output

    rows = sorted(rows, key=lambda r: (r["N"], r["t"], r["T"]))
    target = output(path, "csv", inputs=inputs, ours=_is_export, what="CSV file")
    with atomic(target, "csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=EXPORT_COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow(with_lambda(r))
    return len(rows)


def paper_reference() -> dict:
    """The paper's lambda values (beadchain/data/paper_reference.json)."""
    from .._resources import data_json

    return data_json("paper_reference.json")

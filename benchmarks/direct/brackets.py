"""A bracket [lo, hi] as the DstarResult the direct solve starts from, for the scripts of this folder
(which import it from beside themselves)."""
import csv
import json
from dataclasses import asdict


def given(N: int, t: float, T: float, lo: float, hi: float, protocol=None, dstar=None, err=None, wall_s: float = 0.0,
          note: str = "given bracket"):
    """A search result for the bracket [lo, hi] (default: D* its midpoint, err its half-width, the
    default quasi-static settings), with no runs of its own."""
    import beadchain as bc
    from beadchain.search.dstar import DstarResult

    return DstarResult(t=t, T=T, N=N, dstar=0.5 * (lo + hi) if dstar is None else dstar, lo=lo, hi=hi,
                       err=0.5 * (hi - lo) if err is None else err, err_note=note, lo_run={}, hi_run={},
                       protocol=asdict(bc.Protocol(protocol="quasistatic")) if protocol is None else protocol,
                       wall_s=wall_s)


def from_sweep(path) -> dict:
    """{(N, t, T): its result} of every finished row of a sweep's CSV, at the row's final settings."""
    out = {}
    with open(path) as fh:
        for r in csv.DictReader(fh):
            if r["status"] != "ok" or not r["lo"]:
                continue
            N, t, T = int(r["N"]), float(r["t"]), float(r["T"])
            out[(N, t, T)] = given(N, t, T, float(r["lo"]), float(r["hi"]), protocol=json.loads(r["final_protocol"]),
                                   dstar=float(r["dstar"]), err=float(r["err"]), wall_s=float(r["wall_s"]), note="")
    return out

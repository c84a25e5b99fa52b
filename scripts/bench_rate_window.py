#!/usr/bin/env python
"""A candidate shortcut for runs past contact, measured: slow only the window before the snap.

After first contact a D* search's runs go on at the slow rate its checks ask for, all the way
from contact to the snap.  The rate matters near the instability eps* (a slow passage through
a bifurcation); before it the pair follows its equilibrium path.  The candidate keeps the
approach rate after contact up to a strain eps_w and drives at the slow rate only from there:

    eps_w = eps_c + f (eps_s,fast - eps_c)

with eps_s,fast the snap strain of the same D at the next faster rate (x4, as a search has it
from its earlier level; a faster run snaps later, so eps_s,fast is above eps*) and f a fraction.

For each case the plain run (slow from contact) and the windowed runs are made side by side,
as full runs (no early decision) at both bracket ends of a search of the paper sweep, and their
outcome, eps_c, eps_s, steps and wall time are compared.

    python scripts/bench_rate_window.py [--out data/results/bench_rate_window] [--f 0.5 --f 0.8]

Writes rate_window.csv and rate_window.md (the table) into --out.
"""
from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

# (N, t, T, lo, hi, slow rate_factor): bracket ends of the paper sweep's searches
# (data/results/paper_sweep.csv) and the rate the search's last check ran at
CASES = [
    (2, 0.02, 0.025, 0.054297, 0.0543479034375, 0.02),
    (4, 0.02, 0.025, 0.052941827286362, 0.0530386367409324, 0.02),
    (16, 0.03, 0.045, 0.106733038799428, 0.106796526312287, 0.00125),
    (62, 0.03, 0.045, 0.110451480962366, 0.110506623988308, 0.005),
    (62, 0.03, 0.045, 0.110451480962366, 0.110506623988308, 0.00125),
]
FIELDS = ["N", "t", "T", "D", "end", "rate_factor", "f", "eps_w", "outcome", "eps_contact", "eps_snap", "steps",
          "wall_s", "same_outcome", "d_eps_snap", "speedup"]


def window_driver(slow_from: float):
    """A DynamicDriver that keeps the approach rate after contact up to eps = slow_from."""
    from beadchain.engine.dynamic import DynamicDriver
    from beadchain.engine.inputs import after_contact

    class WindowDriver(DynamicDriver):
        _pending = False

        def touched(self, obs):
            for cmd in ("unfix push_thin", "unfix push_thick", "unfix touch"):
                self.lmp.command(cmd)
            if self.scene.protocol.decide_early:
                self.lmp.command("variable        dthick_c equal ${dthick}")
            self.contact_step, self.contact_eps = self._step, obs.eps
            if obs.eps < slow_from:  # fast until eps_w, checked as often as before contact
                self.lmp.command(f"fix snap all halt {self.num.check_every} v_state > 0 error continue message no")
                self.lmp.command(f"fix window all halt {self.num.check_every} v_eps >= {slow_from!r} "
                                 "error continue message no")
                self._pending = True
            else:
                self._slow()
            return obs

        def _slow(self):
            cmds = after_contact(self.scene, self.num, str(self.paths["series"]))
            if self.scene.protocol.decide_early:
                cmds = cmds[1:]
            for cmd in cmds:
                self.lmp.command(cmd)
            if self._pending:
                self.lmp.command("unfix window")
                self.lmp.command("unfix snap")
            self.lmp.command(f"fix snap all halt {self.num.check_every_after} v_state > 0 error continue message no")
            self._pending = False

        def advance(self):
            if self._pending and self.eps >= slow_from:
                self._slow()
            return super().advance()

    return WindowDriver


def one_run(N, t, T, D, rate_factor, slow_from=None):
    import beadchain as bc
    from beadchain.engine import protocols
    from beadchain.engine.dynamic import DynamicDriver
    from beadchain.engine.runner import LammpsRunner

    p0 = bc.Protocol()
    proto = p0.replace(rate_factor=rate_factor, approach_rate_factor=p0.rate_factor, decide_early=False)
    scene = bc.Scene(t=t, T=T, N=N, D=D, protocol=proto)
    protocols.DRIVERS["dynamic"] = DynamicDriver if slow_from is None else window_driver(slow_from)
    try:
        start = time.perf_counter()
        r = LammpsRunner(reuse_approach=True).run(scene)
        return dict(outcome=r.outcome, eps_contact=r.eps_contact, eps_snap=r.eps_snap, steps=r.steps,
                    wall_s=time.perf_counter() - start)
    finally:
        protocols.DRIVERS["dynamic"] = DynamicDriver


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="data/results/bench_rate_window")
    ap.add_argument("--f", type=float, action="append", default=None, help="window start fraction (repeat)")
    ap.add_argument("--case", type=int, action="append", default=None, help="index into CASES (repeat)")
    args = ap.parse_args()
    fs = args.f or [0.5, 0.8]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for i, (N, t, T, lo, hi, rf) in enumerate(CASES):
        if args.case and i not in args.case:
            continue
        for end, D in (("lo", lo), ("hi", hi)):
            fast = one_run(N, t, T, D, 4 * rf)
            plain = one_run(N, t, T, D, rf)
            base = dict(N=N, t=t, T=T, D=D, end=end, rate_factor=rf)
            rows.append(dict(base, f="", eps_w="", **plain, same_outcome=1, d_eps_snap=0.0, speedup=1.0))
            print(json.dumps(rows[-1]), flush=True)
            for f in fs:
                if fast["eps_snap"] is None or fast["eps_contact"] is None:
                    continue
                eps_w = fast["eps_contact"] + f * (fast["eps_snap"] - fast["eps_contact"])
                win = one_run(N, t, T, D, rf, slow_from=eps_w)
                d = (None if win["eps_snap"] is None or plain["eps_snap"] is None
                     else win["eps_snap"] - plain["eps_snap"])
                rows.append(dict(base, f=f, eps_w=eps_w, **win, same_outcome=int(win["outcome"] == plain["outcome"]),
                                 d_eps_snap=d, speedup=plain["wall_s"] / win["wall_s"]))
                print(json.dumps(rows[-1]), flush=True)
    with open(out / "rate_window.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=FIELDS)
        w.writeheader()
        w.writerows(rows)
    lines = ["# Slow only the window before the snap: the candidate against the plain run", "",
             "Full runs at both bracket ends; eps_w = eps_c + f (eps_s at rate x 4 - eps_c).", "",
             "| N | t | T | end | rate_factor | f | outcome | eps_c | eps_s | d eps_s | steps | wall s | plain / window |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        es = "" if r["eps_snap"] is None else f"{r['eps_snap']:.6f}"
        de = "" if r["d_eps_snap"] in (None, "") else f"{r['d_eps_snap']:+.1e}"
        lines.append(f"| {r['N']} | {r['t']:g} | {r['T']:g} | {r['end']} | {r['rate_factor']:g} | {r['f'] or 'plain'} | "
                     f"{r['outcome']} | {r['eps_contact']:.6f} | {es} | {de} | {r['steps']} | {r['wall_s']:.1f} | "
                     f"{r['speedup']:.2f} |")
    (out / "rate_window.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()

"""The ``beadchain`` command line.

    beadchain run --t 0.026 --T 0.072 --N 62 --D 0.12      one scene -> outcome
    beadchain run ... --write-input DIR                     inputs for a plain lmp binary
    beadchain theory --N 62 --t 0.026 --T 0.072              xi_N and the Bellini-truss numbers

Errors in the input are reported as one line naming the parameter and its valid
range, without a traceback, and the exit code is 2.
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import click

from ._version import __version__
from .model import theory
from .errors import BeadchainError, ParameterError
from .model.scene import PROTOCOLS, Protocol, Scene
from .search.start import FAST_BANDS, first_settings


def _fmt(x) -> str:
    return "-" if x is None else f"{x:.6g}"


def _fail(exc):
    click.echo(f"Error: {' '.join(str(exc).split()) or type(exc).__name__}", err=True)
    sys.exit(2)


PROTOCOL_HELP = ("'quasistatic': the rate -> 0, push -> 0 limit computed directly, by continuation of stable "
                 "equilibria on LAMMPS forces (a snap runs as damped dynamics at fixed strain); 'dynamic': damped "
                 "molecular dynamics at a finite rate, push and imperfection (MODEL.md).")


def scene_options(with_D: bool = True, protocol: str = "quasistatic"):
    """Click options for the scene and its protocol; every one names its default and unit."""

    def deco(f):
        opts = [
            click.option("--t", "t", type=float, required=True, help="Thin beam thickness t, in units of the beam length L (0 < t < T)."),
            click.option("--T", "T", type=float, required=True, help="Thick beam thickness T, in units of L (T < 0.5)."),
            click.option("--N", "N", type=int, required=True, help="Segments per beam (integer >= 2; 2 is a Bellini truss, 62 approximates the continuum)."),
        ]
        if with_D:
            opts.append(click.option("--D", "D", type=float, required=True, help="Distance between the beams' centre lines, in units of L (> (t+T)/2)."))
        opts += [
            click.option("--Ec", "Ec", type=float, default=1e4, show_default=True, help="Hertz contact modulus E_c in units of Young's modulus E (hard-contact limit: large)."),
            click.option("--protocol", type=click.Choice(PROTOCOLS), default=protocol, show_default=True, help=PROTOCOL_HELP),
            click.option("--rate", type=float, default=None, help="Strain rate d(eps)/dt in units of sqrt(E/rho)/L. [default: from --rate-factor]"),
            click.option("--rate-factor", type=float, default=None, help=f"Default rate: this many thin-beam buckling strains per radian of the thin beam's slowest bending oscillation. [default: {Protocol.rate_factor:g}; `dstar` and `sweep` start at " + _bands() + " (measured to hold there; their rate check shows it on every case)]"),
            click.option("--gamma", type=float, default=None, help="Viscous damping rate gamma (force -gamma m v) in units of sqrt(E/rho)/L. [default: from --damping-ratio]"),
            click.option("--damping-ratio", type=float, default=Protocol.damping_ratio, show_default=True, help="Default gamma = 2 x this x the thin beam's slowest bending frequency (1 = critical)."),
            click.option("--dt-factor", type=float, default=Protocol.dt_factor, show_default=True, help="Timestep as a fraction of the stable limit 2/omega_max of the stiffest mode, in (0, 1]."),
            click.option("--eps-max", type=float, default=None, help="Largest strain before a run ends as no-contact/unresolved. [default: max(0.05, 3 xi_N (t+T)^2)]"),
            click.option("--push", type=float, default=Protocol.push, show_default=True, help="Lateral push on each beam toward the other until first contact: the mean deflection it gives the unstrained beam, in units of that beam's thickness."),
            click.option("--check-strain", type=float, default=None, help="Dynamic: strain between checks of the outcome (first contact is looked for at every MD step) [default: eps_b(thin)/200, at least 400 MD steps]. Quasi-static: the strain to which contact and every loss of stability are located; the largest strain step is 1600 x this [default: 2.5e-5 x xi_N (t+T)^2, at most 6.25e-5 x that]."),
            click.option("--max-steps", type=int, default=None, help="Step budget per run. [default: what eps-max needs, +10%]"),
            click.option("--wall-limit", type=float, default=Protocol.wall_limit, show_default=True, help="Wall-time budget per run, in seconds (a search run again with a larger one reuses the runs it finished)."),
            click.option("--force-tol", type=float, default=Protocol.force_tol, show_default=True, help="Quasi-static only: Newton's method stops when every force component is below this, in units of the force per node that bends its beam by its own thickness."),
            click.option("--fd-step", type=float, default=Protocol.fd_step, show_default=True, help="Quasi-static only: finite-difference step of the Hessian (central differences of LAMMPS forces), in units of t."),
            click.option("--kick", type=float, default=Protocol.kick, show_default=True, help="Quasi-static only: where the equilibrium loses stability the state steps off along the softest mode by this much, in units of t; the sign picks the direction."),
            click.option("--imperfection", type=float, default=Protocol.imperfection, show_default=True, help="Antisymmetric (odd in y) lateral force on every free node for the whole run, in units of the force that bends a beam by its thickness, in [0, 0.01]; it seeds the antisymmetric modes a generic imperfection would (0: an exactly mirror-symmetric run)."),
        ]
        for o in reversed(opts):
            f = o(f)
        return f

    return deco


def _bands() -> str:
    return "; ".join(f"{rf:g} for N = {n} at {lo:g} <= T/t <= {hi:g}" for n, lo, hi, rf in FAST_BANDS)


def build_scene(kw: dict, D=None) -> Scene:
    """The Scene of the options; an unset --rate-factor is Protocol's default (``dstar`` and
    ``sweep`` then start from :func:`beadchain.search.start.first_settings` instead)."""
    rate_factor = kw.pop("rate_factor")
    proto = Protocol(
        rate=kw.pop("rate"), rate_factor=Protocol.rate_factor if rate_factor is None else rate_factor,
        gamma=kw.pop("gamma"),
        damping_ratio=kw.pop("damping_ratio"), dt_factor=kw.pop("dt_factor"), eps_max=kw.pop("eps_max"),
        push=kw.pop("push"), check_strain=kw.pop("check_strain"), max_steps=kw.pop("max_steps"),
        wall_limit=kw.pop("wall_limit"), protocol=kw.pop("protocol"), force_tol=kw.pop("force_tol"),
        imperfection=kw.pop("imperfection"), fd_step=kw.pop("fd_step"), kick=kw.pop("kick"),
    )
    return Scene(t=kw.pop("t"), T=kw.pop("T"), N=kw.pop("N"), D=kw.pop("D") if D is None else D,
                 Ec=kw.pop("Ec"), protocol=proto)


def _progress_printer(enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    bar = {"bar": None}

    def show(info: dict):
        if bar["bar"] is None:
            bar["bar"] = tqdm(total=info["max_steps"], unit="step", unit_scale=True, file=sys.stderr, leave=False)
        b = bar["bar"]
        b.set_postfix_str(f"eps={info['eps']:.5f} {info['phase']}")
        b.update(info["step"] - b.n)

    show.bar = bar
    return show


class _Main(click.Group):
    """The command group: a failure the user can cause (bad values, unreadable or unwritable
    files, a wrong database) is one line on stderr and exit code 2, never a traceback."""

    def main(self, *args, standalone_mode: bool = True, **kw):
        if not standalone_mode:
            return super().main(*args, standalone_mode=False, **kw)
        from .interrupts import terminate_as_interrupt

        terminate_as_interrupt()  # SIGTERM cleans up as Ctrl-C does (workers, temporary folders)
        try:
            code = super().main(*args, standalone_mode=False, **kw)
        except click.UsageError as exc:  # a bad flag or value: one line, naming it
            hint = f" (see '{exc.ctx.command_path} --help')" if exc.ctx is not None else ""
            _fail(exc.format_message() + hint)
        except click.ClickException as exc:
            _fail(exc.format_message())
        except click.Abort:
            click.echo("Aborted.", err=True)
            sys.exit(1)
        sys.exit(code if isinstance(code, int) else 0)

    def invoke(self, ctx):
        import sqlite3

        try:
            return super().invoke(ctx)
        except (BeadchainError, OSError, sqlite3.Error, UnicodeError) as exc:
            msg = str(exc).strip().splitlines()
            _fail(" ".join(msg) if msg else type(exc).__name__)


@click.group(cls=_Main, context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(__version__, prog_name="beadchain")
def main():
    """Pairs of compressed elastic beams as bead chains in LAMMPS.

    Two clamped beams of thickness t < T, N segments each, D apart, are
    compressed; they buckle toward each other, touch, and one snaps.  For
    D < D* the thick beam snaps, for D > D* the thin one.  Units: lengths in
    beam lengths L, stresses in Young's modulus E, time in L sqrt(rho/E).
    The model is MODEL.md (see the README).
    """


@main.command("run")
@scene_options(with_D=True, protocol="dynamic")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object (outcome, eps_contact, eps_snap, steps, dt, wall_s, ...).")
@click.option("--write-input", "write_dir", type=click.Path(file_okay=False), default=None, help="Write the LAMMPS input, data and table files for a plain lmp binary into DIR, and do not run.")
@click.option("--dump", "dump_path", type=click.Path(dir_okay=False), default=None, help="Also write a trajectory (LAMMPS dump: id mol type x y, full precision) to this file.")
@click.option("--progress/--no-progress", default=None, help="Progress bar on stderr. [default: when stderr is a terminal]")
def run_cmd(as_json, write_dir, dump_path, progress, **kw):
    """Run one scene and print which beam snapped.

    Prints the outcome (thick, thin, apart, no-contact or unresolved), the
    contact strain eps_c, the snapping strain eps_s, the steps, the timestep
    (and which mode limits it) and the wall time.
    """
    from .engine.inputs import write_inputs
    from .engine.runner import LammpsRunner

    try:
        scene = build_scene(kw)
        if write_dir is not None:
            if dump_path or as_json:
                raise ParameterError("write_input", write_dir, "writes the input files and runs nothing: "
                                     f"{'--dump' if dump_path else '--json'} does not apply to it (drop one)")
            if scene.protocol.protocol != "dynamic":
                click.echo("note: a plain lmp input cannot express the continuation (Newton steps, Hessians and "
                           "stability checks run in Python on LAMMPS forces); writing the dynamic protocol's input",
                           err=True)
                scene = scene.with_protocol(protocol="dynamic")
            import shlex

            from .files import begins_with, output, write_text

            try:
                Path(write_dir).mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise ParameterError("write_input", write_dir, f"cannot be made a folder ({exc.strerror})") from None
            howto = output(Path(write_dir) / "HOWTO.txt", "write_input",
                           ours=lambda p: begins_with(p, b"Run with a plain LAMMPS", empty=False), what="HOWTO.txt")
            paths = write_inputs(scene, write_dir, standalone=True)
            how = f"cd {shlex.quote(str(write_dir))} && lmp -in {shlex.quote(paths['input'].name)}\n"
            write_text(howto, "write_input", "Run with a plain LAMMPS binary (packages MOLECULE and GRANULAR): " + how)
            click.echo(f"wrote {', '.join(str(p) for k, p in paths.items() if k != 'series')}")
            click.echo(f"run it with: {how}", nl=False)
            return
        if progress is None:
            progress = sys.stderr.isatty()
        from .engine.numerics import resolve

        num = resolve(scene)
        if num.est_seconds > 10 and scene.protocol.protocol == "dynamic":
            click.echo(f"note: {num.cost_summary()}", err=True)
        printer = _progress_printer(progress)
        dump = {"path": dump_path} if dump_path else None
        result = LammpsRunner(progress=printer).run(scene, dump=dump)
        if printer is not None and printer.bar["bar"] is not None:
            printer.bar["bar"].close()
    except BeadchainError as exc:
        _fail(exc)
    if as_json:
        click.echo(json.dumps(result.to_dict()))
        return
    click.echo(f"outcome      {result.outcome}")
    click.echo(f"eps_contact  {_fmt(result.eps_contact)}")
    click.echo(f"eps_snap     {_fmt(result.eps_snap)}")
    click.echo(f"steps        {result.steps}")
    click.echo(f"dt           {result.dt:.4g}  (limited by {result.dt_limit})")
    click.echo(f"wall_s       {result.wall_s:.2f}")
    d = result.diagnostics
    if d.get("events") is not None:
        snaps = sum(1 for e in d["events"] if e["kind"] == "snap")
        click.echo(f"continuation {d['strain_steps']} strain steps, {d['hessians']} Hessians, {d['force_calls']} force "
                   f"calls, {len(d['events'])} losses of stability ({snaps} left by a snap, {d['snap_md_steps']} MD steps)")


@main.command("dstar")
@scene_options(with_D=False)
@click.option("--tol", type=float, default=1e-4, show_default=True, help="Bisection tolerance on D (final bracket width), in units of L; also the largest shift of D* a check may show before the settings are refined.")
@click.option("--workers", type=int, default=1, show_default=True, help="Distances run at once per round, one process and LAMMPS instance each (multi-section); at most the machine's cores.")
@click.option("--guess", type=float, default=None, help="First D to try, in ((t+T)/2, 1) (it changes the number of runs, not the result). [default: this model's measured lambda x (t+T), beadchain/data/lambda_measured.json: by T/t for N = 2, 4, 62 inside the table, else lambda_N; else (t+T)(1/2 + sqrt(xi_N/2))]")
@click.option("--spread", type=float, default=None, help="Relative half-width of the start around --guess, and the first outward step (doubling after), in (0, 0.5). [default: 0.003 on a row of the by-T/t table, up to half the change of lambda between rows, 0.03 from lambda_N]")
@click.option("--verify/--no-verify", default=True, show_default=True, help="Check both ends of the final bracket with push / 10, rate / 4 and imperfection / 10 (and, where the slower rate starts after contact, that rate from contact), refining the settings where an end flips; the error is measured from these checks. --no-verify gives an unchecked bracket.")
@click.option("--decide-early/--full-runs", default=True, show_default=True, help="End a run as 'thin' once the thick beam has been pushed back into its own side (the thin beam's snap is then certain), instead of simulating the snap; the checks run the thin end of the bracket in full as well.")
@click.option("--coast-rate-factor", type=float, default=Protocol.coast_rate_factor, show_default=True, help="The shared approach path crosses the stretch from 4 x the thin beam's buckling strain to 0.85 x the thick beam's (less the strain the damping needs to settle it) at this rate, in --rate-factor units, where it is faster than the approach; its states there are never started from (MODEL.md). Only where the thick beam buckles at more than about 8.5 x the thin one's strain.")
@click.option("--no-coast", is_flag=True, help="The approach path at the approach rate throughout (no coast).")
@click.option("--cache", "cache_path", type=click.Path(dir_okay=False), default=None, help="File of finished runs (JSON lines); a repeated or resumed search reruns nothing. [default: runs.jsonl in the folder $BEADCHAIN_CACHE, else in ~/.cache/beadchain]")
@click.option("--no-cache", is_flag=True, help="Neither read nor write any cache: finished runs and the shared approach phase are computed afresh and kept in memory only.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object (dstar, lo, hi, err, status, checks, levels, runs, wall_s, ...; with --method direct, 'direct' as well); progress stays on stderr.")
@click.option("--method", type=click.Choice(["bisect", "direct"]), default="bisect", show_default=True, help="direct: after the verified bisection, solve for the bifurcation point the loading path passes through at D* (quasi-static protocol only), confirmed by two runs at D_c -+ 1% of the bracket's width; printed beside the bisection's D*, with the difference. Where the case does not confirm it, says so and the bisection's D* stands.")
def dstar_cmd(tol, workers, guess, spread, verify, decide_early, coast_rate_factor, no_coast, cache_path, no_cache,
              as_json, method, **kw):
    """Find the critical distance D* for (t, T, N), verified on the case itself.

    Brackets D* (the low end gives 'thick', the high end 'thin') and shrinks the bracket by
    workers+1 per round until it is narrower than --tol.  The default protocol, quasi-static,
    follows stable equilibria by continuation (no rate, push or imperfection to converge):
    both ends are run again with the strain step / 4, Newton's tolerance / 10, the Hessian's
    difference step / 10, the step-off / 10 and the snap's damping x 2 and / 2, refining a
    setting whose check moves D* by more than --tol / 2.  With --protocol dynamic both ends
    are run again with the push / 10, the rate / 4 and the antisymmetric
    imperfection / 10: MODEL.md's D* is the limit of all three.  Where an end flips, the
    shift is measured and, if it exceeds --tol / 2, the settings are refined and the search
    goes on (where the rate / 4 moved D* that far, both ends are also run at that rate with
    the imperfection / 10: if they hold, the flip was the imperfection's bias at the slower
    rate, and the rate is not refined).  The error is built from these checks (below --tol
    when converged).  A switch
    that keeps moving with the push is
    reported as push-dependent; cases without a clean thick->thin switch are errors, never
    turned into a number.
    """
    from .engine.approach import disk_cache
    from .search.dstar import Pair, default_cache_path, find_dstar
    from .search.bisect import cap_workers

    try:
        # (first_settings leaves an explicit --rate, and the quasi-static protocol, as given)
        by_regime = kw["rate_factor"] is None
        scene = build_scene(kw, D=kw["t"] + kw["T"])
        scene = scene.with_protocol(coast_rate_factor=None if no_coast else coast_rate_factor)
        if by_regime:
            scene = scene.replace(protocol=first_settings(scene.t, scene.T, scene.N, scene.protocol))
        workers = cap_workers(workers, note=lambda m: click.echo(m, err=True))
        if no_cache and cache_path:
            raise ParameterError("cache", cache_path, "and --no-cache contradict each other: give one")
        cache = None if no_cache else (cache_path or default_cache_path())

        def progress(info):
            if info.get("phase"):
                click.echo(f"level {info['level']}: {info['phase']} at [{_fmt(info['lo'])}, {_fmt(info['hi'])}]", err=True)
                return
            click.echo(f"round {info['round']}: {info['runs']} runs, bracket [{_fmt(info['lo'])}, {_fmt(info['hi'])}]",
                       err=True)

        if method == "direct" and scene.protocol.protocol != "quasistatic":
            raise ParameterError("method", method, "direct follows the quasi-static continuation: drop --protocol dynamic")
        pair = Pair(scene.t, scene.T, scene.N, scene.Ec)
        with disk_cache(not no_cache):
            res = find_dstar(pair, tol=tol, protocol=scene.protocol,
                             workers=workers, guess=guess, cache=cache, progress=progress, spread=spread, verify=verify,
                             decide_early=decide_early)
        direct = None
        if method == "direct":
            from .search.direct import find_dstar_direct

            direct = find_dstar_direct(pair, res, progress=lambda m: click.echo(m, err=True))
    except BeadchainError as exc:
        _fail(exc)
    if as_json:
        out = res.to_dict()
        if direct is not None:
            out["direct"] = direct.to_dict()
        click.echo(json.dumps(out))
        return
    click.echo(f"D*        {res.dstar:.6g} +- {res.err:.2g}  (lambda = D*/(t+T) = {res.lam:.5g})  [{res.status}]")
    click.echo(f"bracket   [{res.lo:.6g} {res.lo_run['outcome']}, {res.hi:.6g} {res.hi_run['outcome']}]")
    click.echo(f"eps_snap  {_fmt(res.lo_run.get('eps_snap'))} (low end), {_fmt(res.hi_run.get('eps_snap'))} (high end)")
    click.echo(f"runs      {len(res.runs)} (checks included) in {res.rounds} rounds, wall {res.wall_s:.1f} s")
    click.echo(f"error     {res.err_note}")
    for lv in res.levels:
        p = lv["protocol"]
        if p["protocol"] == "quasistatic":
            head = (f"settings  quasi-static, check_strain {_fmt(p['check_strain'])}, force_tol {p['force_tol']:.1e}, "
                    f"fd_step {p['fd_step']:.1e}, kick {p['kick']:.1e}: ")
            click.echo(head + f"[{lv['lo']:.6g}, {lv['hi']:.6g}]"
                       + (f", flipped: {', '.join(lv['flipped'])}" if lv["flipped"] else ", every check held"))
            continue
        head = (f"settings  push {p['push']:.1e}, rate_factor {p['rate_factor']:g}, imperfection {p['imperfection']:.1e}"
                + (f", that rate from eps = {p['slow_from']:.4g}" if p.get("slow_from") is not None else "")
                + f"{', ' + p['protocol'] if p['protocol'] != 'dynamic' else ''}: ")
        if lv.get("unclean"):
            click.echo(head + f"no clean switch ({lv['unclean']}); push / 10")
            continue
        click.echo(head + f"[{lv['lo']:.6g}, {lv['hi']:.6g}]"
                   + (f", flipped: {', '.join(lv['flipped'])}" if lv["flipped"] else ", every check held")
                   + (" (the rate's flip is the imperfection's bias: with the imperfection / 10 as well both ends held)"
                      if lv.get("explained_by_joint_check") else "")
                   + ("; rate and imperfection refined together" if lv.get("joint_refined") else ""))
    click.echo(f"regime    {res.regime}")
    if direct is not None:
        if direct.status == "confirmed":
            within = "within" if abs(direct.difference) <= res.err else "OUTSIDE"
            click.echo(f"direct    D_c = {direct.dstar:.9g}: {direct.below} at D_c - {direct.delta:.2g}, {direct.above} at "
                       f"D_c + {direct.delta:.2g}; D_c - D* = {direct.difference:+.2g}, {within} the bisection's err "
                       f"({direct.wall_s:.1f} s)")
        else:
            click.echo(f"direct    {direct.status}: {direct.note}; the bisection's D* stands ({direct.wall_s:.1f} s)")
    if res.status != "converged":
        click.echo(f"warning   {res.status}: the +- above is the measured spread, not a converged error (see error)", err=True)


@main.command("sweep")
@click.option("--N", "Ns", type=int, multiple=True, required=True, help="Segments per beam; repeat for several (--N 2 --N 4 --N 62).")
@click.option("--pairs", "pairs_file", type=click.Path(exists=True, dir_okay=False), default=None, help="CSV file with columns t and T.")
@click.option("--grid", default=None, help="Grid of pairs: t=START:STOP:COUNT,T=START:STOP:COUNT (pairs with t < T).")
@click.option("--max-sum", type=float, default=None, help="Keep only pairs with t + T below this.")
@click.option("--db", "db_path", type=click.Path(dir_okay=False), required=True, help="SQLite database of finished tasks (created if missing; finished tasks are skipped).")
@click.option("--workers", type=int, default=None, help="Worker processes of the local dask cluster. [default: one per core]")
@click.option("--scheduler", default=None, help="Address of an existing dask scheduler (tcp://HOST:PORT), e.g. one started with dask-jobqueue on SLURM.")
@click.option("--tol", type=float, default=1e-4, show_default=True, help="Bisection tolerance on D for each task.")
@click.option("--Ec", "Ec", type=float, default=1e4, show_default=True, help="Contact modulus.")
@click.option("--protocol", type=click.Choice(PROTOCOLS), default="quasistatic", show_default=True, help="Protocol of every run: " + PROTOCOL_HELP)
@click.option("--rate-factor", type=float, default=None, help="Strain rate of every task's first settings, as in `beadchain run --help`. [default: as `beadchain dstar`: " + f"{Protocol.rate_factor:g}; " + _bands() + "]")
@click.option("--cache", "cache_path", type=click.Path(dir_okay=False), default=None, help="Run cache shared by the tasks. [default: beside the database]")
@click.option("--progress/--no-progress", default=True, help="Progress bar on stderr (tasks done, running, ETA).")
@click.option("--json", "as_json", is_flag=True, help="Print the summary and every task of the database as one JSON object.")
def sweep_cmd(Ns, pairs_file, grid, max_sum, db_path, workers, scheduler, tol, Ec, protocol, rate_factor, cache_path, progress, as_json):
    """D* for every (t, T) pair and every N, into a SQLite database; safe to interrupt and rerun.

    Each (t, T, N) is one task (a D* search as in `beadchain dstar`), run on a dask
    cluster: a local one with one single-threaded worker per core, or --scheduler.
    A killed sweep loses no finished task; rerun the same command to continue.
    """
    from .study.sweep import make_tasks, parse_grid, read_pairs, run_sweep

    try:
        if (pairs_file is None) == (grid is None):
            raise BeadchainError("give exactly one of --pairs FILE.csv or --grid t=..,T=..")
        pairs = read_pairs(pairs_file) if pairs_file else parse_grid(grid, max_sum)
        if max_sum is not None:
            if not (math.isfinite(max_sum) and max_sum > 0):
                raise ParameterError("max_sum", max_sum, "must be a positive number (the largest t + T swept)")
            pairs = [p for p in pairs if p[0] + p[1] < max_sum]
        if not pairs:
            raise ParameterError("grid" if grid else "pairs", grid or pairs_file,
                                 "gives no pair with t < T" + (f" and t + T < {max_sum:g}" if max_sum is not None else "")
                                 + ": nothing to sweep")
        proto = Protocol(protocol=protocol, rate_factor=Protocol.rate_factor if rate_factor is None else rate_factor)
        cache = cache_path or str(Path(db_path).with_suffix(".runs.jsonl"))
        tasks = make_tasks(pairs, Ns, tol, proto, Ec, cache, first_rate_by_regime=rate_factor is None)
        summary = run_sweep(tasks, db_path, workers=workers, scheduler=scheduler, progress=progress)
    except BeadchainError as exc:
        _fail(exc)
    from .study.sweep import read_rows, with_lambda

    rows = sorted((with_lambda(r) for r in read_rows(db_path)), key=lambda r: (r["N"], r["t"], r["T"]))
    if as_json:
        click.echo(json.dumps(dict(summary=summary, tasks=rows)))
        return
    click.echo(f"{'N':>4} {'t':>8} {'T':>8} {'D*':>10} {'err':>8} {'lambda':>8} {'runs':>5} {'wall s':>8}  status")
    for r in rows:
        if r.get("dstar") is not None:
            click.echo(f"{r['N']:>4} {r['t']:>8g} {r['T']:>8g} {r['dstar']:>10.6f} {r['err']:>8.1e} "
                       f"{r['lambda']:>8.4f} {r['runs']:>5} {r['wall_s']:>8.1f}  {r['status']}")
        else:
            click.echo(f"{r['N']:>4} {r['t']:>8g} {r['T']:>8g} {'-':>10} {'-':>8} {'-':>8} {'-':>5} "
                       f"{(r.get('wall_s') or 0):>8.1f}  {r['status']}: {' '.join(str(r.get('message') or '').split())[:120]}")
    click.echo(f"tasks {summary['total']}: {summary['skipped']} already finished, {summary['finished']} run now "
               f"({summary['failed']} without a clean D*)" + (f", wall {summary['wall_s']:.1f} s" if "wall_s" in summary else ""))


@main.command("fit")
@click.option("--db", "db_path", type=click.Path(exists=True, dir_okay=False), required=True, help="Database written by `beadchain sweep`.")
@click.option("--max-sum", type=float, default=0.15, show_default=True, help="Fit over t + T below this.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default=None, help="Also write the figures (PNG and PDF) here.")
@click.option("--include-unclean", is_flag=True, help="Also fit D* whose switch is set by contact before the thick beam buckles.")
@click.option("--json", "as_json", is_flag=True, help="Print the fits as JSON.")
def fit_cmd(db_path, max_sum, out_dir, include_unclean, as_json):
    """lambda_N from D* = lambda (t + T), least squares through the origin over t + T < --max-sum,
    with its standard error and the scatter of D*/(t+T), beside the paper's values."""
    from .analysis.plots import lambda_figures
    from .study.sweep import fit_db, paper_reference, read_rows

    try:
        fits = fit_db(db_path, max_sum, include_unclean)
    except BeadchainError as exc:
        _fail(exc)
    paper = paper_reference()
    if as_json:
        click.echo(json.dumps(dict(fits={str(k): v for k, v in fits.items()}, paper=paper, max_sum=max_sum)))
    else:
        click.echo(f"D* = lambda (t + T), fit over t + T < {max_sum}")
        click.echo(f"{'N':>4} {'n':>3} {'lambda':>9} {'std err':>8} {'scatter':>8} {'unclean out':>11}   paper (bead chains)")
        for N, f in fits.items():
            ref = paper["bead_chain"].get(str(N))
            refs = f"{ref['lambda']} +- {ref['err']}" if ref else "-"
            click.echo(f"{N:>4} {f['n']:>3} {f['lambda']:>9.4f} {f['se']:>8.4f} {f['scatter']:>8.4f} {f['excluded_unclean']:>11}   {refs}")
        click.echo("by T/t band (weighted by each D*'s err):")
        for N, f in fits.items():
            for b in f["by_ratio"]:
                hi = f"{b['ratio_max']:g}" if b["ratio_max"] is not None else "inf"
                click.echo(f"{N:>4}  T/t in [{b['ratio_min']:g}, {hi}): n = {b['n']:>2}, lambda = {b['lambda']:.4f} +- {b['se']:.4f}")
        click.echo(f"paper: FEM {paper['fem']['lambda']} +- {paper['fem']['err']}, experiment "
                   f"{paper['experiment']['lambda']} +- {paper['experiment']['err']}")
    if out_dir:
        rows = [r for r in read_rows(db_path) if r["status"] == "ok"]
        for v in lambda_figures(rows, fits, paper, Path(out_dir), max_sum).values():
            click.echo(f"figure {v}", err=as_json)


@main.command("export")
@click.option("--db", "db_path", type=click.Path(exists=True, dir_okay=False), required=True, help="Database written by `beadchain sweep`.")
@click.option("--csv", "csv_path", type=click.Path(dir_okay=False), required=True, help="CSV file to write (columns N,t,T,dstar,err,lambda first, then the bracket, strains, costs and versions).")
def export_cmd(db_path, csv_path):
    """Every task of a sweep database as one CSV file."""
    from .engine.runner import check_output_path
    from .study.sweep import check_database, export_csv

    check_database(db_path)
    n = export_csv(db_path, check_output_path(csv_path, "csv"))
    click.echo(f"wrote {n} tasks to {csv_path}")


@main.command("inspect")
@click.argument("path", type=click.Path(exists=True, dir_okay=False))
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default=None, help="Folder for the figures. [default: PATH's folder / <name>-figures]")
@click.option("--no-animation", is_flag=True, help="Skip the GIF (and MP4 where ffmpeg exists).")
@click.option("--json", "as_json", is_flag=True, help="Print the re-derived outcome and snap shapes as JSON.")
def inspect_cmd(path, out_dir, no_animation, as_json):
    """Read a trajectory written by `beadchain run --dump PATH` (with MDAnalysis), re-derive
    the outcome, eps_c and eps_s from it, classify the snap shape, and draw the beam shapes,
    the centre nodes and the mean deflections against strain, and an animation."""
    from .analysis.trajectory import Trajectory

    try:
        traj = Trajectory(path)  # checks the dump (complete frames) and its sidecar against each other
        d = traj.derive()
        shape = traj.snap_shape()
        out = Path(out_dir) if out_dir else Path(path).with_name(Path(path).stem + "-figures")
        figs = traj.figures(out, animation=not no_animation)
    except BeadchainError as exc:
        _fail(exc)
    if as_json:
        click.echo(json.dumps(dict(derived=d, snap_shape=shape, figures={k: str(v) for k, v in figs.items()})))
        return
    click.echo(f"outcome      {d['outcome']}  (from the trajectory)")
    click.echo(f"eps_contact  {_fmt(d['eps_contact'])}")
    click.echo(f"eps_snap     {_fmt(d['eps_snap'])}")
    for name, e in shape.items():
        kind = e["shape"] or "n/a (N = 2: no antisymmetric mode)"
        click.echo(f"{name:5s} beam before the snap: {kind}; eps = {e['eps']:.5g} vs Pandey 6.73 tau^2 = {e['pandey_eps']:.5g}")
    for k, v in figs.items():
        click.echo(f"figure       {k}: {v}")


@main.command("pitchfork")
@scene_options(with_D=False, protocol="dynamic")
@click.option("--dstar", "dstar_value", type=float, default=None, help="D* to centre on. [default: found with `dstar` at --tol]")
@click.option("--tol", type=float, default=1e-4, show_default=True, help="Tolerance of the D* search when --dstar is not given.")
@click.option("--delta", type=float, default=0.01, show_default=True, help="Relative offset: runs at D*(1 - delta) and D*(1 + delta).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="pitchfork", show_default=True, help="Folder for trajectories and the figure.")
def pitchfork_cmd(dstar_value, tol, delta, out_dir, **kw):
    """Runs at D*(1 -+ delta) and plots the mean position <x> = (x_1 + x_2)/2 of the two
    centre nodes against strain: tracking each other, then branching (paper's Fig. 5c)."""
    from .study.pitchfork import pitchfork

    scene = build_scene(kw, D=kw["t"] + kw["T"])
    res = pitchfork(scene, Path(out_dir), delta=delta, dstar=dstar_value, tol=tol)
    click.echo(f"D* = {res.dstar:.6g}; runs: {', '.join(res.labels)}")
    click.echo(f"figure: {res.figure}")


@main.command("theory")
@click.option("--N", "N", type=int, required=True, help="Segments per beam (integer >= 2).")
@click.option("--t", "t", type=float, default=None, help="Thin beam thickness (optional: adds buckling strains and Bellini predictions).")
@click.option("--T", "T", type=float, default=None, help="Thick beam thickness.")
@click.option("--xi", "xi_value", type=float, default=None, help="Use this xi in the Bellini formulas instead of the chain's own xi_N (e.g. 0.75).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def theory_cmd(N, t, T, xi_value, as_json):
    """xi_N of the discrete chain (linear stability) and, given t and T, the buckling strains
    and the leading-order Bellini-truss pair: D* = (t+T)(1/2 + sqrt(xi/2)), eps* = xi (t+T)^2,
    both from the closed form and, independently, from the discriminant 4p^3 + 27q^2 of the
    pair's quartic energy (the pitchfork p = q = 0, solved numerically)."""
    out = theory.summary(N, t, T, xi_value)
    if as_json:
        click.echo(json.dumps(out))
    else:
        for k, v in out.items():
            click.echo(f"{k:22s} {v:.6g}" if isinstance(v, float) else f"{k:22s} {v}")


if __name__ == "__main__":  # pragma: no cover
    main()

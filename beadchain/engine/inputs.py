"""The one place that turns a scene into LAMMPS input files.

``write_inputs(scene, folder)`` renders the Jinja2 templates of
``lammps_templates/`` into three files: the input script, the data file with
the beads and their topology, and the tabulated part of the bending energy.
The rendered input holds only what the scene needs (no dump unless one is
asked for) and, with ``standalone=True``, the run control that makes it a
complete job for a plain ``lmp`` binary.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import jinja2
import numpy as np

from .._version import __version__
from ..model import theory
from .._resources import package_dir
from ..model.energy import BeamConstants
from .numerics import Numerics, resolve
from ..model.scene import Scene

def safe_table_length(at_least: int) -> int:
    """Smallest table length n >= at_least for which theta = 180 degrees exactly falls in bin n-2.

    LAMMPS's angle_table looks up bin int(theta / delta), delta = pi/(n-1), and then reads
    entry bin+1: at theta = pi exactly (a perfectly straight triplet, cos = -1 after rounding)
    the bin is n-1 for most n and the read falls one past the end of the table (uninitialised
    memory; NaN there blew up a run).  For some n the product pi * (1/delta) rounds below n-1,
    so the lookup stays inside.  IEEE double arithmetic, as in LAMMPS.
    """
    n = at_least
    while int(math.pi * (1.0 / (math.pi / (n - 1)))) >= n - 1:
        n += 1
    return n


TABLE_POINTS = safe_table_length(1801)  # about 0.1 degree spacing; spline of a smooth remainder

INPUT_NAME = "in.beadchain"
DATA_NAME = "beads.data"
TABLE_NAME = "bending.table"
SERIES_NAME = "series.txt"


def template_dir() -> Path:
    """The folder of the Jinja2 templates.

    Installed, they are the package data ``beadchain.lammps_templates`` (mapped from the
    repository's top-level ``lammps_templates/``); in a source checkout that is not
    installed (or shadows the installed package) they are read from that folder directly.
    """
    return package_dir("beadchain.lammps_templates", "lammps_templates", "scene.in.j2")


_UNSAFE_IN_PATH = ('"', "'", "\n", "\r", "\0")


def lammps_quote(path) -> str:
    """A file name as one quoted LAMMPS argument.

    Inside quotes LAMMPS neither substitutes variables ($) nor starts comments (#), and a
    space stays part of the name.  A name with a quote, a newline or a NUL could still end the
    argument or the command, so it is refused: no path ever reaches the LAMMPS parser as free text.
    """
    text = str(path)
    bad = [c for c in _UNSAFE_IN_PATH if c in text]
    if bad:
        from ..errors import ParameterError

        raise ParameterError("path", text, "must not contain quotes, newlines or NUL characters "
                                           "(it is written into the LAMMPS input); set TMPDIR or the folder to a plain path")
    return f'"{text}"'


@lru_cache(maxsize=1)
def _environment() -> jinja2.Environment:
    return _environment_at(str(template_dir()))


@lru_cache(maxsize=4)
def _environment_at(folder: str) -> jinja2.Environment:
    """One environment per template folder: it keeps its compiled templates (compiling them anew
    took longer than a whole N = 2 run), and reloads one whose file changed."""
    loader = jinja2.FileSystemLoader(folder)
    env = jinja2.Environment(loader=loader, undefined=jinja2.StrictUndefined, keep_trailing_newline=True)
    env.filters["q"] = lammps_quote
    return env


@dataclass(frozen=True)
class Topology:
    """Atoms, bonds and angles of the two chains; IDs follow j = -1..N+1 per beam."""

    atoms: list
    bonds: list
    angles: list
    ids: dict


def initial_offsets(scene: Scene, numerics: Numerics) -> tuple:
    """Lateral offsets of the free nodes at the start: each beam's static (linear) response to
    its push at eps = 0, so the run starts at rest in equilibrium instead of with a sudden load.

    Scaled down where it would close more than half the gap, so no run starts in contact.
    """
    out = []
    for tau, f in ((scene.t, numerics.push_thin), (scene.T, -numerics.push_thick)):
        u = np.linalg.solve(theory.lateral_stiffness(tau, scene.N), np.full(scene.N - 1, f))
        out.append(np.concatenate([[0.0, 0.0], u, [0.0, 0.0]]))
    # never start in contact: close at most half of the gap (beams placed just above contact)
    gap = scene.D - 0.5 * (scene.t + scene.T)
    closing = float(np.max(out[0]) - np.min(out[1]))
    if closing > 0.5 * gap:
        scale = 0.5 * gap / closing
        out = [o * scale for o in out]
    return tuple(out)


def build_topology(scene: Scene, numerics: Numerics | None = None, start=None, copies: int = 1) -> Topology:
    """Beads, bonds, angles and ID ranges.  ``start`` (from beadchain.engine.approach) gives
    positions relative to each beam's centre line and velocities, in atom-ID order.

    ``copies`` > 1 repeats the pair that many times, in the same place: copy r's atom IDs follow
    copy r - 1's, and its atom types are 2 r + 1 (thin) and 2 r + 2 (thick), so that the input
    can keep each copy's contact to itself (:func:`copy_exclusions`).  The ID ranges are copy 0's."""
    N = scene.N
    per = N + 3
    atoms, bonds, angles = [], [], []
    ids = {}
    offsets = initial_offsets(scene, numerics or resolve(scene))
    for b, (tau, x0, mol) in enumerate(((scene.t, -0.5 * scene.D, 1), (scene.T, 0.5 * scene.D, 2))):
        first = b * per + 1  # atom ID of j = -1
        for k in range(per):
            j = k - 1
            a = dict(id=first + k, type=mol, mol=mol, x=x0 + offsets[b][k], y=-0.5 + j / N, diameter=tau, vx=0.0, vy=0.0)
            if start is not None:
                i = first + k - 1
                a.update(x=x0 + start.rel[i, 0], y=start.rel[i, 1], vx=start.vel[i, 0], vy=start.vel[i, 1])
            atoms.append(a)
        for k in range(per - 1):
            bonds.append((mol, first + k, first + k + 1))
        for k in range(1, per - 1):  # angle centred on node j = k - 1 = 0..N
            angles.append((mol, first + k - 1, first + k, first + k + 1))  # cosine part
        for k in range(1, per - 1):
            angles.append((mol + 2, first + k - 1, first + k, first + k + 1))  # table part
        name = "thin" if mol == 1 else "thick"
        ids[f"{name}_free"] = f"{first + 2}:{first + N}"  # j = 1..N-1
        ids[f"{name}_j0"] = first + 1  # the atom ID of node j = 0 (j = ID - this)
        ids[f"{name}_lo"] = (first, first + 1)  # j = -1, 0
        ids[f"{name}_hi"] = (first + N + 1, first + N + 2)  # j = N, N+1
    pair = (atoms[:], bonds[:], angles[:])
    for r in range(1, copies):
        off = r * len(pair[0])
        atoms += [dict(a, id=a["id"] + off, type=a["type"] + 2 * r) for a in pair[0]]
        bonds += [(b[0], b[1] + off, b[2] + off) for b in pair[1]]
        angles += [(a[0], a[1] + off, a[2] + off, a[3] + off) for a in pair[2]]
    ids["lo"] = " ".join(str(i) for i in ids.pop("thin_lo") + ids.pop("thick_lo"))
    ids["hi"] = " ".join(str(i) for i in ids.pop("thin_hi") + ids.pop("thick_hi"))
    return Topology(atoms, bonds, angles, ids)


def copy_exclusions(copies: int) -> list:
    """The atom-type pairs (thin of one copy, thick of another) whose contact the input excludes:
    each copy of the pair touches only itself (within a beam, contact is excluded anyway)."""
    return [(2 * a + 1, 2 * b + 2) for a in range(copies) for b in range(copies) if a != b]


def bending_table_rows(kb: float, n: int = TABLE_POINTS):
    """Rows (theta in degrees, E, -dE/dtheta per degree) of E = k_b (phi^2/2 - 1 + cos phi)."""
    theta = np.linspace(0.0, 180.0, n)
    phi = np.deg2rad(180.0 - theta)
    energy = kb * (0.5 * phi**2 - 1.0 + np.cos(phi))
    # dE/dtheta = -dE/dphi = -kb (phi - sin phi); force = -dE/dtheta, per radian, then per degree
    force = kb * (phi - np.sin(phi)) * (math.pi / 180.0)
    return list(zip(theta.tolist(), energy.tolist(), force.tolist()))


@lru_cache(maxsize=32)
def _table_text(kb_thin: float, kb_thick: float) -> str:
    return _environment().get_template("bending.table.j2").render(
        tables=[
            dict(keyword="THIN", rows=bending_table_rows(kb_thin)),
            dict(keyword="THICK", rows=bending_table_rows(kb_thick)),
        ]
    )


# a trajectory frame: id mol type x y z (z = 0: MDAnalysis reads 3D) and the bead diameter, full precision
DUMP_COLUMNS = "id mol type x y z diameter"
DUMP_MODIFY = "format float %.17g sort id"
# one sample of the series (fix print): columns eps, dthin, dthick, contact, state
SAMPLE = '"${eps} ${dthin} ${dthick} ${contact} ${state}"'


def write_frame(path, append: bool = True) -> str:
    """The command that writes the current state as one frame of the dump at ``path``."""
    return (f"write_dump all custom {lammps_quote(path)} {DUMP_COLUMNS} modify {DUMP_MODIFY} "
            f"append {'yes' if append else 'no'}")


def after_contact(scene: Scene, num: Numerics, series: str, dump: dict | None = None) -> list:
    """LAMMPS commands run at first contact, besides removing the push.  With ``decide_early``
    the thick beam's deflection at contact is kept (the early decision measures from it).  In
    dynamics, first contact is found at any step (a touch of stiff beads can bounce apart
    between two checks), so where it falls between two samples the contact state is sampled
    too (and, with a ``dump`` {path, every}, written as a frame): the series and the trajectory
    hold the state the push was removed in.  Where the rate after contact differs from the
    approach rate, the rate switch (:func:`rate_switch`) follows, unless the protocol's
    ``slow_from`` defers it (:func:`slow_window`).  The same list serves the Python drivers and
    the standalone input."""
    first = ["variable        dthick_c equal ${dthick}"] if scene.protocol.decide_early else []
    if num.protocol != "dynamic":
        return first
    first += [f"variable        off_check equal (step%{num.check_every})!=0",
              f'if "${{off_check}}" then """print {SAMPLE} append {lammps_quote(series)} screen no"""']
    if dump is not None:
        first += [f"variable        off_frame equal (step%{dump['every']})!=0",
                  f'if "${{off_frame}}" then "undump traj" """{write_frame(dump["path"])}""" '
                  f'"""dump traj all custom {dump["every"]} {lammps_quote(dump["path"])} {DUMP_COLUMNS}""" '
                  f'"dump_modify traj {DUMP_MODIFY} append yes"']
    if slow_window(scene, num):
        return first
    return first + rate_switch(num, series)


def slow_window(scene: Scene, num: Numerics) -> bool:
    """Does the rate switch wait for ``slow_from`` (instead of coming at first contact)?"""
    return scene.protocol.slow_window and num.rate != num.approach_rate


def fast_steps(scene: Scene, num: Numerics, eps: float) -> int:
    """MD steps at the approach rate from strain ``eps`` (first contact) to ``slow_from``."""
    return max(0, int(math.ceil((scene.protocol.slow_from - eps) / (num.approach_rate * num.dt))))


def rate_switch(num: Numerics, series: str) -> list:
    """The clamp pairs re-driven at the rate after contact, the strain variable continued from
    the strain at the switch, and the samples taken at the new check interval (nothing where
    the two rates are equal)."""
    if num.rate == num.approach_rate:
        return []
    return drive_at(num.rate) + [
        "unfix           record",
        f"fix             record all print {num.check_every_after} {SAMPLE} append {lammps_quote(series)} screen no",
    ]


def drive_at(r: float) -> list:
    """The clamp pairs re-driven at strain rate ``r`` from now on, the strain variable continued
    from the strain it has now (the rate switch after contact, and the approach path's coast)."""
    return [
        "variable        eps_c equal ${eps}",
        "variable        t_c equal $(time:%.17g)",
        "unfix           drive_lo",
        "unfix           drive_hi",
        f"fix             drive_lo lo move linear 0.0 {0.5 * r:.17g} 0.0",
        f"fix             drive_hi hi move linear 0.0 {-0.5 * r:.17g} 0.0",
        f"variable        eps equal ${{eps_c}}+{r:.17g}*(time-${{t_c}})",
    ]


def box(scene: Scene) -> dict:
    margin = 0.6
    return dict(xlo=-0.5 * scene.D - margin, xhi=0.5 * scene.D + margin, ylo=-0.5 - margin, yhi=0.5 + margin)


def render(scene: Scene, files: dict, standalone: bool = False, dump: dict | None = None,
           numerics: Numerics | None = None, start=None, copies: int = 1) -> dict:
    """Render the three files' texts; ``files`` names them as the input script refers to them.

    ``start`` (a :class:`beadchain.engine.driver.SavedState`) starts the run from a saved state
    before contact (see beadchain.engine.approach); default: eps = 0, at rest.  ``copies`` > 1
    (quasi-static only): that many non-interacting copies of the pair in one instance, whose
    forces one LAMMPS call evaluates at as many states (the force engine's batched Hessian).
    """
    num = numerics or resolve(scene)
    if copies != 1 and (num.protocol != "quasistatic" or standalone or dump is not None or start is not None):
        raise ValueError("copies of the pair are the quasi-static force engine's, without dump, start or run control")
    topo = build_topology(scene, num, start, copies)
    thin, thick = BeamConstants(scene.t, scene.N), BeamConstants(scene.T, scene.N)
    title = f"t={scene.t:g} T={scene.T:g} N={scene.N} D={scene.D:g} Ec={scene.Ec:g}"
    env = _environment()
    p = dict(num.to_dict())
    p["max_steps"] = num.max_steps
    ctx = dict(
        version=__version__,
        eps0=0.0 if start is None else float(start.eps),
        title=title,
        s=scene,
        p=p,
        files=files,
        ids=topo.ids,
        m=dict(thin=thin.mass, thick=thick.mass),
        k=dict(
            l=thin.l, ks_thin=thin.ks, ks_thick=thick.ks, kb_thin=thin.kb, kb_thick=thick.kb,
            kn=4.0 / 3.0 * scene.Ec,
        ),
        push=dict(thin=num.push_thin, thick=num.push_thick),
        imp=dict(thin=num.imp_thin, thick=num.imp_thick, on=scene.imperfection_acts),
        o=dict(eb_thin=num.eb_thin, eb_thick=num.eb_thick, floor_thin=num.floor_thin, floor_thick=num.floor_thick),
        ke_max=num.ke_max,
        skin=0.5 * scene.t,
        table_points=TABLE_POINTS,
        check_every=num.check_every,
        check_after=num.check_every_after,
        after_contact=after_contact(scene, num, files["series"], dump),
        window=dict(on=slow_window(scene, num), rate_switch=rate_switch(num, files["series"])),
        sample=SAMPLE,
        dump_columns=DUMP_COLUMNS,
        dump_modify=DUMP_MODIFY,
        thermo_every=max(num.check_every, num.max_steps // 100),
        standalone=standalone,
        dump=dump,
        copies=copies,
        exclusions=copy_exclusions(copies),
    )
    data = env.get_template("beads.data.j2").render(
        title=title, atoms=topo.atoms, bonds=topo.bonds, angles=topo.angles, n_angle_types=4, n_atom_types=2 * copies, box=box(scene),
        velocities=start is not None,
    )
    table = _table_text(thin.kb, thick.kb)
    script = env.get_template("scene.in.j2").render(**ctx)
    return {"input": script, "data": data, "table": table}


def write_inputs(scene: Scene, folder, standalone: bool = True, dump: dict | None = None,
                 numerics: Numerics | None = None, start=None, copies: int = 1) -> dict:
    """Write input, data and table files into ``folder``; returns their paths.

    File names inside the input are relative to ``folder`` when standalone
    (run ``lmp -in in.beadchain`` from inside it), absolute otherwise.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = {
        "input": folder / INPUT_NAME,
        "data": folder / DATA_NAME,
        "table": folder / TABLE_NAME,
        "series": folder / SERIES_NAME,
    }
    if standalone:
        names = {key: path.name for key, path in paths.items()}
    else:
        names = {key: str(path.resolve()) for key, path in paths.items()}
    texts = render(scene, names, standalone=standalone, dump=dump, numerics=numerics, start=start, copies=copies)
    if standalone:
        # a user's folder: never through a symlink, never over a file that is not ours, each file
        # complete or not there (beadchain.files)
        from ..files import output, write_text

        targets = {key: output(paths[key], "write_input", ours=_ours, what="LAMMPS input file") for key in texts}
        for key, text in texts.items():
            write_text(targets[key], "write_input", text)
        return paths
    for key, text in texts.items():
        paths[key].write_text(text)
    return paths


def _ours(path: Path) -> bool:
    """A file this package wrote into a --write-input folder (its first line names beadchain)."""
    with open(path, "rb") as fh:
        head = fh.read(200)
    return head == b"" or b"beadchain" in head.split(b"\n")[0]


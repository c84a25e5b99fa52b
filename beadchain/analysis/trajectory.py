"""Reading a run's trajectory with MDAnalysis, re-deriving its outcome, and drawing it.

    traj = Trajectory("run.lammpstrj")     # the dump written by `beadchain run --dump`
    traj.outcome, traj.eps_contact, traj.eps_snap
    traj.figures("out/")                    # shapes, centre nodes, deflections, animation

The dump holds id, mol, type, x, y, z (z = 0) at full precision, one frame per
outcome check; ``<dump>.json`` beside it holds the scene and the numerics, from
which each frame's strain follows (eps = eps0 + rate * dt * step).

MDAnalysis's LAMMPSDUMP reader shifts positions by the box's lower bounds;
:func:`load_positions` adds them back (read from the dump's own BOX BOUNDS
lines), so the positions are LAMMPS's.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from ..model import theory
from ..model.outcome import state as state_codes
from ..engine.result import STATE_CODES, snap_strain
from ..engine.dumpfile import DumpError, check_sidecar, scan_dump
from ..model.scene import Scene

PANDEY = 6.73  # Pandey et al. 2014: eps = 6.73 tau^2, asymmetric snapping of a transversely loaded buckled beam


def read_sidecar(path: Path) -> dict:
    """The JSON file ``<dump>.json`` written beside a dump by ``beadchain run --dump``."""
    from ..errors import ParameterError
    from ..files import read_text

    side = Path(str(path) + ".json")
    if not side.exists():
        raise DumpError(f"{side} not found; inspect needs the .json file that `beadchain run --dump` writes "
                        "beside the dump")
    try:
        meta = json.loads(read_text(side, "sidecar"))
    except ParameterError as exc:
        raise DumpError(f"the sidecar {side}: {exc}") from None
    except ValueError as exc:
        raise DumpError(f"the sidecar {side} is not readable JSON ({type(exc).__name__})") from None
    if not isinstance(meta, dict):
        raise DumpError(f"the sidecar {side} is not a beadchain run description")
    return meta


def strain_of_steps(meta: dict, steps: np.ndarray) -> np.ndarray:
    """Each frame's strain from its step: the sidecar's piecewise-linear ``strain`` map
    [[s0, e0, k], ...] (eps = e0 + k (s - s0) from step s0 on), or eps0 + rate dt s."""
    if meta.get("frame_eps") is not None:  # quasi-static: one frame per accepted strain step
        eps = np.asarray(meta["frame_eps"], dtype=float)
        if eps.shape != steps.shape:
            raise DumpError(f"the sidecar lists {eps.size} frame strains for {steps.size} frames")
        return eps
    segments = meta.get("strain")
    if not segments:
        n = meta["numerics"]
        return meta.get("eps0", 0.0) + n["rate"] * n["dt"] * steps
    eps = np.empty_like(steps)
    for s0, e0, k in segments:
        at = steps >= s0
        eps[at] = e0 + k * (steps[at] - s0)
    return eps


def box_lower_bounds(path: Path) -> list:
    """(xlo, ylo) of every frame, from the dump's ITEM: BOX BOUNDS lines."""
    lows = []
    with open(path) as fh:
        for line in fh:
            if line.startswith("ITEM: BOX BOUNDS"):
                xlo = float(fh.readline().split()[0])
                ylo = float(fh.readline().split()[0])
                lows.append((xlo, ylo))
    return lows


def universe(path):
    """The dump as an MDAnalysis Universe whose positions are LAMMPS's own.

    MDAnalysis's LAMMPSDUMP reader shifts every frame by its box's lower bounds; a
    transformation adds them back, frame by frame (read from the dump's BOX BOUNDS lines).
    """
    import warnings

    import MDAnalysis as mda

    path = Path(path)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Guessed all Masses")
        u = mda.Universe(str(path), format="LAMMPSDUMP", dt=1.0)
    lows = np.asarray(box_lower_bounds(path), dtype=float)

    def unshift(ts):
        ts.positions[:, 0] += lows[ts.frame, 0]
        ts.positions[:, 1] += lows[ts.frame, 1]
        return ts

    u.trajectory.add_transformations(unshift)
    return u


def load_positions(path):
    """Positions (frames, atoms in ID order, 2), timesteps and atom IDs, via MDAnalysis."""
    u = universe(path)
    order = np.argsort(u.atoms.ids)
    frames, steps = [], []
    for ts in u.trajectory:
        frames.append(u.atoms.positions[order, :2].astype(float))
        steps.append(ts.data.get("step", ts.frame))
    return np.asarray(frames), np.asarray(steps), u.atoms.ids[order]


@dataclass
class Trajectory:
    path: Path
    scene: Scene
    numerics: dict
    positions: np.ndarray  # (frames, 2 (N+3), 2)
    eps: np.ndarray

    def __init__(self, path, meta: Optional[dict] = None):
        from ..errors import ParameterError
        from ..files import check_regular

        if not isinstance(path, (str, Path)) or not str(path):
            raise ParameterError("path", path, "must be the path of a dump written by `beadchain run --dump`")
        self.path = Path(path)
        check_regular(self.path, "path")  # (a FIFO would hang the scan, a device never end it)
        info = scan_dump(self.path)  # a complete dump, or DumpError before anything is read
        if meta is None:
            meta = read_sidecar(self.path)
        try:
            self.scene = Scene.from_dict(meta["scene"])
            self.numerics = meta["numerics"]
            for key in ("rate", "dt", "eb_thin", "eb_thick", "floor_thin", "floor_thick"):
                float(self.numerics[key])
        except (KeyError, TypeError, ValueError) as exc:
            raise DumpError(f"the sidecar of {self.path} is not a beadchain run description ({exc})") from None
        check_sidecar(self.path, meta, info)
        self.positions, steps, _ = load_positions(self.path)
        if not np.all(np.isfinite(self.positions)):
            raise DumpError(f"{self.path} holds coordinates that are not finite numbers (NaN or inf): "
                            "no outcome can be derived from it")
        self.eps = strain_of_steps(meta, np.asarray(steps, dtype=float))

    # -------------------------------------------------------------- geometry
    @property
    def universe(self):
        """The trajectory as an MDAnalysis Universe, positions as LAMMPS wrote them (the reader's
        shift by the box's lower bounds is undone).  Atom IDs 1..N+3 are the thin beam's beads
        j = -1..N+1, then the thick beam's; ``mol`` 1 is thin, 2 thick."""
        return universe(self.path)

    @property
    def per(self) -> int:
        return self.scene.N + 3

    def beam(self, which: str) -> np.ndarray:
        """Positions of one beam's beads j = -1..N+1 in every frame."""
        return self.positions[:, : self.per] if which == "thin" else self.positions[:, self.per:]

    def deflections(self):
        """Mean x - x_clamp over the free nodes, thin and thick, per frame."""
        half = 0.5 * self.scene.D
        free = slice(2, self.scene.N + 1)
        return self.beam("thin")[:, free, 0].mean(axis=1) + half, self.beam("thick")[:, free, 0].mean(axis=1) - half

    def centre_x(self):
        """x of each beam's centre node (j = N/2; for odd N the mean of the two middle nodes)."""
        N = self.scene.N
        idx = [N // 2 + 1] if N % 2 == 0 else [N // 2 + 1, N // 2 + 2]
        return self.beam("thin")[:, idx, 0].mean(axis=1), self.beam("thick")[:, idx, 0].mean(axis=1)

    def in_contact(self) -> np.ndarray:
        rc = 0.5 * (self.scene.t + self.scene.T)
        a, b = self.beam("thin"), self.beam("thick")
        d = np.linalg.norm(a[:, :, None, :] - b[:, None, :, :], axis=3)
        return (d <= rc).any(axis=(1, 2))

    # -------------------------------------------------------------- outcome
    def series(self) -> np.ndarray:
        dthin, dthick = self.deflections()
        contact = self.in_contact()
        s = state_codes(self.eps, dthin, dthick, self.numerics)
        return np.column_stack([self.eps, dthin, dthick, contact.astype(float), s])

    def derive(self) -> dict:
        """Outcome, eps_c and eps_s from the trajectory alone."""
        s = self.series()
        touched = np.nonzero(s[:, 3] > 0)[0]
        if len(touched) == 0:
            return dict(outcome="no-contact", eps_contact=None, eps_snap=None, frame_contact=None, frame_decided=None)
        k = int(touched[0])
        decided = [i for i in range(k, len(s)) if int(s[i, 4]) in STATE_CODES]
        if not decided:
            return dict(outcome="unresolved", eps_contact=float(s[k, 0]), eps_snap=None, frame_contact=k, frame_decided=None)
        j = decided[0]
        outcome = STATE_CODES[int(s[j, 4])]
        return dict(outcome=outcome, eps_contact=float(s[k, 0]), eps_snap=snap_strain(s[: j + 1], outcome, float(s[k, 0])),
                    frame_contact=k, frame_decided=j)

    @property
    def outcome(self) -> str:
        return self.derive()["outcome"]

    # -------------------------------------------------------------- snap shape
    def snap_shape(self) -> dict:
        """Symmetric/antisymmetric content of each beam's deflection through the snap.

        The deflection of the free nodes (x - x_clamp) is projected on the clamped chain's
        lowest symmetric and antisymmetric buckling modes in every frame from first contact
        until the outcome is decided.  ``symmetric`` is the largest symmetric amplitude before
        the snap (eps_s is the zero crossing of the snapping beam's mean deflection, halfway
        through), ``transit_antisymmetric`` the largest antisymmetric amplitude from that frame
        to the decision, ``antisymmetric`` the antisymmetric amplitude in that frame.  A beam is
        called asymmetric when ``transit_antisymmetric`` exceeds half of ``symmetric``: a beam
        that snaps through its symmetric mode keeps a small antisymmetric amplitude on the way,
        one that snaps asymmetrically tilts by an amount comparable to its buckled amplitude.
        Pandey et al.'s threshold eps = 6.73 tau^2 for asymmetric snapping of a transversely
        loaded buckled beam is given beside it (``eps`` is the frame just before eps_s).
        N = 2 has no antisymmetric mode (one free node): shape None.
        """
        d = self.derive()
        out = {}
        if d["frame_decided"] is None or d["eps_snap"] is None:
            return out
        k = int(d["frame_contact"])
        i = max(k, int(np.searchsorted(self.eps, d["eps_snap"])) - 1)
        j = max(i, int(d["frame_decided"]))
        for name, tau, x0 in (("thin", self.scene.t, -0.5 * self.scene.D), ("thick", self.scene.T, 0.5 * self.scene.D)):
            u = self.beam(name)[k: j + 1, 2: self.scene.N + 1, 0] - x0
            entry = dict(eps=float(self.eps[i]), pandey_eps=PANDEY * tau**2, above_pandey=bool(self.eps[i] > PANDEY * tau**2))
            if self.scene.N < 3:
                entry.update(symmetric=float(np.max(np.abs(u[: i - k + 1].mean(axis=1)))), antisymmetric=None,
                             transit_antisymmetric=None, shape=None)
            else:
                sym, anti = theory.clamped_modes(self.scene.N)
                a_s, a_a = np.abs(u @ sym), np.abs(u @ anti)
                p = int(np.argmax(a_s[: i - k + 1]))
                ref, peak = float(a_s[p]), float(np.max(a_a[p:]))
                entry.update(symmetric=ref, antisymmetric=float(a_a[i - k]), transit_antisymmetric=peak,
                             shape="asymmetric" if peak > 0.5 * ref else "symmetric")
            out[name] = entry
        return out

    # -------------------------------------------------------------- pictures
    def figures(self, out, animation: bool = True) -> dict:
        from . import plots

        return plots.trajectory_figures(self, Path(out), animation=animation)

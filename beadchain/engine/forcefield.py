"""LAMMPS as a force engine: energy, forces and Hessian of the free coordinates at given positions.

In the manner of ASE's ``LAMMPSlib`` calculator, one LAMMPS instance, loaded with the input that
:mod:`beadchain.engine.inputs` renders from the templates, is kept open and answers "energy and
forces at these positions": the positions are written into LAMMPS's own array (in atom-ID
order; the input turns atom sorting off, so the local order never changes) and ``run 1 pre no
post no`` evaluates the force field without moving anything (no fix integrates).  ``run 0``
with ``pre no`` would not recompute the forces after the positions changed.

The Hessian of the free coordinates is a central difference of LAMMPS's forces over a colouring
of its sparsity pattern: a node of a chain couples only to the nodes within two places of it
(bending), and a thin bead to the thick beads it touches (contact).  Nodes whose coupled sets do
not overlap are displaced together, so a Hessian costs 4 force calls per colour (x and y, plus and
minus), 20 for two chains apart (five colours each, shared), a few more in contact.
:mod:`beadchain.model.energy` is the independent statement of the same energy that this Hessian is
tested against (tests/test_continuation.py).

Coordinates: ``q`` is the flat vector (x_1, y_1, x_2, y_2, ...) of the free nodes, thin beam
j = 1..N-1 first, then the thick beam; the end nodes and clamp beads sit where the strain puts them.
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from ..model.energy import chain_positions
from ..model.scene import Scene
from .inputs import box, write_inputs
from .lammps import new_instance
from .numerics import Numerics


class OutsideBox(ArithmeticError):
    """A trial state put a bead outside the simulation box (a diverging iteration)."""


class LammpsForceField:
    """One LAMMPS instance holding a scene's two chains, answering energies, forces and Hessians."""

    def __init__(self, scene: Scene, folder: Path, numerics: Numerics, D: Optional[float] = None):
        if scene.protocol.protocol != "quasistatic":
            scene = scene.with_protocol(protocol="quasistatic")
        self.scene = scene if D is None else scene.replace(D=D)
        self.num = numerics
        N = self.scene.N
        self.N, self.per = N, N + 3
        self.paths = write_inputs(self.scene, Path(folder), standalone=False, numerics=numerics)
        self.lmp = new_instance()
        self.lmp.file(str(self.paths["input"]))
        self.lmp.command("run 0 post no")  # set up once: neighbour lists, forces
        ids = np.asarray(self.lmp.numpy.extract_atom("id")).astype(int)
        self.local = np.argsort(ids)  # local index of atom ID i + 1
        j = np.arange(self.per) - 1
        self.free_j = np.nonzero((j >= 1) & (j <= N - 1))[0]  # positions within a chain of j = 1..N-1
        self.free_ids = np.concatenate([self.free_j, self.per + self.free_j])  # 0-based atom-ID order
        self.free_local = self.local[self.free_ids]
        # LAMMPS keeps atoms in ID order here (atom_modify sort 0): the free beads of both chains are
        # then two runs of local indices, written and read as slices, not index arrays
        self._free_runs = None
        fl = self.free_local
        n1 = len(self.free_j)
        if np.all(np.diff(fl[:n1]) == 1) and np.all(np.diff(fl[n1:]) == 1):
            self._free_runs = (slice(int(fl[0]), int(fl[n1 - 1]) + 1), slice(int(fl[n1]), int(fl[-1]) + 1), n1)
        self.n = 2 * len(self.free_ids)
        b = box(self.scene)
        self._lo, self._hi = np.array([b["xlo"], b["ylo"]]), np.array([b["xhi"], b["yhi"]])
        self._inside = min(-b["xlo"], b["xhi"], -b["ylo"], b["yhi"])
        self.calls = 0
        self._colour_cache: dict = {}
        self._fixed = np.setdiff1d(np.arange(2 * self.per), self.free_ids)
        self._cached: dict = {}
        # the library's extract_atom with a return type of its own (the module's handle has its
        # return type reset by every extract_atom call): a row-pointer array, read for its first row
        import ctypes

        self._extract = self.lmp.lib["lammps_extract_atom"]
        self._extract.argtypes = [ctypes.c_void_p, ctypes.c_char_p]
        self._extract.restype = ctypes.POINTER(ctypes.c_void_p)
        self.eps = None
        self.set_strain(0.0)

    def array(self, name: str) -> np.ndarray:
        """LAMMPS's per-atom array ``name`` ('x', 'v', 'f') as a NumPy view, kept while LAMMPS keeps
        the array where it was (its address is asked for at every use, from the library directly:
        under a microsecond, against ten for a new view)."""
        rows = self._extract(self.lmp.lmp, name.encode())
        addr = rows[0] if rows else None  # where the data block starts
        held = self._cached.get(name)
        if held is None or held[0] != addr:
            held = (addr, self.lmp.numpy.extract_atom(name))
            self._cached[name] = held
        return held[1]

    # ------------------------------------------------------------------ positions
    def straight(self, eps: float) -> np.ndarray:
        """All beads (atom-ID order, shape (2 (N+3), 2)) of both chains straight at strain eps."""
        D = self.scene.D
        return np.vstack([chain_positions(self.N, -0.5 * D, eps), chain_positions(self.N, 0.5 * D, eps)])

    def set_strain(self, eps: float):
        """Put the end nodes and clamp beads where strain ``eps`` puts them."""
        if eps == self.eps:
            return
        x = self.array("x")
        full = self.straight(eps)
        fixed = self._fixed
        x[self.local[fixed], 0] = full[fixed, 0]
        x[self.local[fixed], 1] = full[fixed, 1]
        self.eps = eps

    def q_straight(self, eps: float) -> np.ndarray:
        return self.straight(eps)[self.free_ids].ravel()

    def positions(self, q: np.ndarray) -> np.ndarray:
        """All beads in atom-ID order for free coordinates q at the current strain."""
        full = self.straight(self.eps)
        full[self.free_ids] = np.reshape(q, (-1, 2))
        return full

    def _place(self, q: np.ndarray):
        xy = np.reshape(q, (-1, 2))
        # never hand LAMMPS a bead outside its box (or a NaN): its neighbour binning does not check
        # (first against the box's inscribed square: two reductions, where the full test is 10 us)
        if not (q.max() < self._inside and q.min() > -self._inside):
            if not ((xy > self._lo).all() and (xy < self._hi).all()):  # (a NaN fails every comparison)
                raise OutsideBox("a bead left the box")
        x = self.array("x")
        if self._free_runs is None:
            x[self.free_local, :2] = xy
        else:
            a, b, n1 = self._free_runs
            x[a, :2] = xy[:n1]
            x[b, :2] = xy[n1:]

    # ------------------------------------------------------------------ energy and forces
    def forces(self, q: np.ndarray) -> np.ndarray:
        """Forces (minus the energy gradient) on the free coordinates at q."""
        self._place(q)
        self.lmp.command("run 1 pre no post no")
        self.calls += 1
        if self._free_runs is None:
            return self.array("f")[self.free_local, :2].ravel()
        a, b, _ = self._free_runs
        f = self.array("f")
        return np.concatenate((f[a, :2], f[b, :2])).ravel()

    def energy(self, q: np.ndarray) -> float:
        """MODEL.md's energy (stretching, bending, contact) at q."""
        self.forces(q)
        return float(self.lmp.get_thermo("pe"))  # total, not per atom (thermo_modify norm no)

    def contact_pairs(self, q: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(thin free index, thick free index) pairs closer than the contact distance plus margin."""
        xy = np.reshape(q, (-1, 2))
        n = len(self.free_j)
        d = np.linalg.norm(xy[:n, None, :] - xy[None, n:, :], axis=2)
        a, b = np.nonzero(d < 0.5 * (self.scene.t + self.scene.T) + margin)
        return np.column_stack([a, n + b])

    def colours(self, q: np.ndarray, h: float = 0.0) -> list:
        """Groups of free nodes whose forces' responses do not overlap (a distance-2 colouring of
        the coupling graph: bending within two places along a chain, contact between the beams),
        each with the rows of the Hessian its displacements reach.  Kept per set of contacts."""
        # pairs that touch, or could within a finite-difference step (both beads displaced by h)
        pairs = self.contact_pairs(q, margin=4.0 * h)
        key = pairs.tobytes()
        cached = self._colour_cache.get(key)
        if cached is None:
            cached = self._colour(pairs)
            if len(self._colour_cache) > 64:
                self._colour_cache.clear()
            self._colour_cache[key] = cached
        return cached

    def _colour(self, pairs: np.ndarray) -> list:
        n = len(self.free_j)
        nodes = 2 * n
        nb = [set() for _ in range(nodes)]
        for c in (0, n):
            for i in range(n):
                for k in (i + 1, i + 2):
                    if k < n:
                        nb[c + i].add(c + k)
                        nb[c + k].add(c + i)
        for a, b in pairs:
            nb[a].add(b)
            nb[b].add(a)
        reach = [nb[i] | {i} for i in range(nodes)]
        groups: list = []
        used: list = []  # per colour: the nodes whose forces it already touches
        for i in range(nodes):
            for c, touched in enumerate(used):
                if not (reach[i] & touched):
                    groups[c].append(i)
                    touched |= reach[i]
                    break
            else:
                groups.append([i])
                used.append(set(reach[i]))
        out = []
        for group in groups:
            rows = [np.array(sorted(2 * k + d for k in reach[i] for d in (0, 1))) for i in group]
            out.append((np.array(group), np.concatenate(rows), np.concatenate([np.full(len(r), i) for r, i in zip(rows, group)])))
        return out

    def hessian(self, q: np.ndarray, h: float) -> np.ndarray:
        """The Hessian of the energy in the free coordinates at q: central differences of the
        forces with step ``h`` over the colour groups, symmetrised."""
        H = np.zeros((self.n, self.n))
        for nodes, rows, owner in self.colours(q, h):
            for comp in (0, 1):
                dq = np.zeros(self.n)
                dq[2 * nodes + comp] = h
                fp = self.forces(q + dq)
                fm = self.forces(q - dq)
                H[rows, 2 * owner + comp] = -(fp[rows] - fm[rows]) / (2.0 * h)  # d(gradient)
        return 0.5 * (H + H.T)

    def close(self):
        try:
            self.lmp.close()
        except Exception:  # pragma: no cover
            pass

"""LAMMPS as a force engine: forces and Hessian of the free coordinates at given positions.

In the manner of ASE's ``LAMMPSlib`` calculator, one LAMMPS instance, loaded with the input that
:mod:`beadchain.engine.inputs` renders from the templates, is kept open and answers "forces at
these positions": the positions are written into LAMMPS's own array (in atom-ID order; the input
turns atom sorting off, so the local order never changes) and ``run 1 pre no post no`` evaluates
the force field without moving anything (no fix integrates).  ``run 0`` with ``pre no`` would
not recompute the forces after the positions changed.  No energy is tallied: a force call that
tallies none is cheaper, and LAMMPS's granular pair style (the Hertz contact) tallies none at all.

The Hessian of the free coordinates is a central difference of LAMMPS's forces over a colouring
of its sparsity pattern: a node of a chain couples only to the nodes within two places of it
(bending), and a thin bead to the thick beads it touches (contact).  Nodes whose coupled sets do
not overlap are displaced together, so a Hessian needs forces at 4 states per colour (x and y, plus
and minus), 20 for two chains apart (five colours each, shared), a few more in contact.  Those
states are evaluated in one LAMMPS call, not one each: a second instance holds that many copies
of the pair in the same place, each touching only itself (:func:`beadchain.engine.inputs.copy_exclusions`),
and one ``run 1`` gives the forces of every copy, each copy's bit for bit those of the scene at its
state.  At N = 62 a Hessian of the chains apart takes about 0.6 ms so, against 1.4 ms with a call
per state.
:mod:`beadchain.model.energy` is the independent statement of the same energy that this Hessian is
tested against (tests/test_continuation.py).

Coordinates: ``q`` is the flat vector (x_1, y_1, x_2, y_2, ...) of the free nodes, thin beam
j = 1..N-1 first, then the thick beam; the end nodes and clamp beads sit where the strain puts them.
"""
from __future__ import annotations

import tempfile
import threading
from pathlib import Path
from typing import Optional

import numpy as np

from ..model.energy import chain_positions
from ..model.scene import D_MAX, Scene
from .inputs import box, write_inputs
from .lammps import new_instance
from .numerics import Numerics


def layout(N: int) -> tuple:
    """The bead numbering of a pair of N-segment chains (N + 3 beads each, thin first, in atom-ID
    order from 0): the positions j = 1..N-1 within a chain, the free beads' and the fixed ones'
    (end nodes and clamp beads) 0-based atom IDs."""
    per = N + 3
    j = np.arange(per) - 1
    free_j = np.nonzero((j >= 1) & (j <= N - 1))[0]
    free_ids = np.concatenate([free_j, per + free_j])
    return free_j, free_ids, np.setdiff1d(np.arange(2 * per), free_ids)


def colouring(n: int, pairs: np.ndarray) -> list:
    """The colour groups of two chains of n free nodes each, thin first, with contacts ``pairs``
    (free node indices): per group its nodes, the Hessian rows their displacements reach, and
    which node each row belongs to (see :meth:`LammpsForceField.colours`)."""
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


class AtomArrays:
    """An instance's per-atom arrays ('x', 'v', 'f') as NumPy views, each kept while LAMMPS keeps
    the array where it was (its address is asked for at every use, from the library directly:
    under a microsecond, against ten or more for a new view)."""

    def __init__(self, lmp):
        import ctypes

        self.lmp = lmp
        # the library's extract_atom with a return type of its own (the module's handle has its
        # return type reset by every extract_atom call): a row-pointer array, read for its first row
        self._extract = lmp.lib["lammps_extract_atom"]
        self._extract.argtypes = [ctypes.c_void_p, ctypes.c_char_p]
        self._extract.restype = ctypes.POINTER(ctypes.c_void_p)
        self._held: dict = {}

    def __call__(self, name: str) -> np.ndarray:
        rows = self._extract(self.lmp.lmp, name.encode())
        addr = rows[0] if rows else None  # where the data block starts
        held = self._held.get(name)
        if held is None or held[0] != addr:
            held = (addr, self.lmp.numpy.extract_atom(name))
            self._held[name] = held
        return held[1]


class OutsideBox(ArithmeticError):
    """A trial state put a bead outside the simulation box (a diverging iteration)."""


class LammpsForceField:
    """One LAMMPS instance holding a scene's two chains, answering forces and Hessians."""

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
        self.free_j, self.free_ids, self._fixed = layout(N)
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
        self._plans: dict = {}
        self._arrays = AtomArrays(self.lmp)
        self.eps = None
        self.batch = copies_of(self.scene, numerics)
        self.batch_calls = 0
        self.set_strain(0.0)

    def array(self, name: str) -> np.ndarray:
        """LAMMPS's per-atom array ``name`` ('x', 'v', 'f') as a NumPy view (:class:`AtomArrays`)."""
        return self._arrays(name)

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

    def set_distance(self, D: float):
        """Put the beams' clamp lines D apart (the scene's D; the end nodes and clamp beads move with
        it, at the current strain).  A D at which the beams overlap is refused, as by Scene."""
        if D == self.scene.D:
            return
        self.scene = self.scene.replace(D=D)
        eps, self.eps = self.eps, None
        self.set_strain(eps)

    def q_straight(self, eps: float) -> np.ndarray:
        return self.straight(eps)[self.free_ids].ravel()

    def positions(self, q: np.ndarray) -> np.ndarray:
        """All beads in atom-ID order for free coordinates q at the current strain."""
        full = self.straight(self.eps)
        full[self.free_ids] = np.reshape(q, (-1, 2))
        return full

    def _check_inside(self, q: np.ndarray):
        # never hand LAMMPS a bead outside its box (or a NaN): its neighbour binning does not check
        # (first against the box's inscribed square: two reductions, where the full test is 10 us)
        if not (q.max() < self._inside and q.min() > -self._inside):
            xy = np.reshape(q, (-1, 2))
            if not ((xy > self._lo).all() and (xy < self._hi).all()):  # (a NaN fails every comparison)
                raise OutsideBox("a bead left the box")

    def _place(self, q: np.ndarray):
        self._check_inside(q)
        xy = np.reshape(q, (-1, 2))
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

    def contact_pairs(self, q: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(thin free index, thick free index) pairs closer than the contact distance plus margin."""
        a, b = np.nonzero(self._distances(q) < 0.5 * (self.scene.t + self.scene.T) + margin)
        return np.column_stack([a, len(self.free_j) + b])

    def touching(self, q: np.ndarray) -> bool:
        """Whether any thin bead is closer to a thick one than the contact distance (a contact pair)."""
        return bool((self._distances(q) < 0.5 * (self.scene.t + self.scene.T)).any())

    def _distances(self, q: np.ndarray) -> np.ndarray:
        """Centre distances of every (thin free bead, thick free bead)."""
        xy = np.reshape(q, (-1, 2))
        n = len(self.free_j)
        dx = xy[:n, None, 0] - xy[None, n:, 0]
        dy = xy[:n, None, 1] - xy[None, n:, 1]
        return np.sqrt(dx * dx + dy * dy)

    def colours(self, q: np.ndarray, h: float = 0.0) -> list:
        """Groups of free nodes whose forces' responses do not overlap (a distance-2 colouring of
        the coupling graph: bending within two places along a chain, contact between the beams),
        each with the rows of the Hessian its displacements reach.  Kept per set of contacts."""
        # pairs that touch, or could within a finite-difference step (both beads displaced by h)
        pairs = self.contact_pairs(q, margin=4.0 * h)
        key = pairs.tobytes()
        cached = self._colour_cache.get(key)
        if cached is None:
            cached = colouring(len(self.free_j), pairs)
            if len(self._colour_cache) > 64:
                self._colour_cache.clear()
            self._colour_cache[key] = cached
        return cached

    def hessian(self, q: np.ndarray, h: float) -> np.ndarray:
        """The Hessian of the energy in the free coordinates at q: central differences of the
        forces with step ``h`` over the colour groups, symmetrised.  The displaced states are
        evaluated in batches of ``copies`` by one LAMMPS call each (the same numbers as
        :meth:`hessian_one_by_one`, in a fraction of its time); ``calls`` counts the states."""
        for shifted in (q + h, q - h):  # every displaced state inside the box (as forces() asks)
            self._check_inside(shifted)
        with self.batch.lock:  # (one instance per pair and process: one Hessian at a time)
            return self._hessian_batched(q, h)

    def _hessian_batched(self, q: np.ndarray, h: float) -> np.ndarray:
        batch = self.batch
        x = batch.array("x")
        if batch.strain != (self.scene.D, self.eps):  # (the copies serve every force field of the pair)
            fixed = np.tile(self.straight(self.eps)[self._fixed], (batch.copies, 1))
            x[batch.fixed, 0] = fixed[:, 0]
            x[batch.fixed, 1] = fixed[:, 1]
            batch.strain = (self.scene.D, self.eps)
        bf = batch.free
        H = np.zeros((self.n, self.n))
        for displaced, plus, minus, entries, f_plus, f_minus, states in self._batches(q, h):
            X = np.tile(q, (batch.copies, 1))  # each job's state +h in one copy, -h in the next
            X.flat[plus] = q[displaced] + h
            X.flat[minus] = q[displaced] - h
            x[bf, 0] = X[:, 0::2]
            x[bf, 1] = X[:, 1::2]
            batch.lmp.command("run 1 pre no post no")
            self.batch_calls += 1
            self.calls += states
            F = batch.array("f")[bf, :2].reshape(-1)
            H.flat[entries] = -(F[f_plus] - F[f_minus]) / (2.0 * h)  # d(gradient)
            x = batch.array("x")  # (where LAMMPS keeps it after the run)
        return 0.5 * (H + H.T)

    def _batches(self, q: np.ndarray, h: float) -> list:
        """The batched Hessian's plan for the colouring at q, per LAMMPS call: the coordinates
        displaced, where they sit in the copies' states (+h, -h), and the Hessian entries with
        the forces (in the copies' flat forces) whose difference they are.  Kept per colouring."""
        colours = self.colours(q, h)
        plan = self._plans.get(id(colours))
        if plan is not None and plan[0] is colours:
            return plan[1]
        n = self.n
        jobs = [(2 * nodes + comp, rows, 2 * owner + comp) for nodes, rows, owner in colours for comp in (0, 1)]
        per_call = self.batch.copies // 2
        batches = []
        for first in range(0, len(jobs), per_call):
            chunk = jobs[first:first + per_call]
            cat = np.concatenate
            displaced = cat([idx for idx, _, _ in chunk])
            plus = cat([2 * s * n + idx for s, (idx, _, _) in enumerate(chunk)])
            entries = cat([rows * n + col for _, rows, col in chunk])
            f_plus = cat([2 * s * n + rows for s, (_, rows, _) in enumerate(chunk)])
            batches.append((displaced, plus, plus + n, entries, f_plus, f_plus + n, 2 * len(chunk)))
        if len(self._plans) > 64:
            self._plans.clear()
        self._plans[id(colours)] = (colours, batches)
        return batches

    def hessian_one_by_one(self, q: np.ndarray, h: float) -> np.ndarray:
        """:meth:`hessian` with every displaced state evaluated by a force call of its own (the
        check of the batched one)."""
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


class Copies:
    """A LAMMPS instance holding ``copies`` copies of a pair in the same place, each touching only
    itself: one force call evaluates the pair at as many states (the batched Hessian of
    :class:`LammpsForceField`).  Its box holds the pair at any D up to D_MAX, so one instance
    serves every force field of the pair in a process (each writes every position it uses)."""

    def __init__(self, scene: Scene, numerics: Numerics):
        # as many copies as a Hessian of the chains apart has displaced states: one call serves it
        self.copies = 4 * len(colouring(scene.N - 1, np.empty((0, 2), dtype=int)))
        wide = scene.replace(D=D_MAX)
        with tempfile.TemporaryDirectory(prefix="beadchain-copies-") as tmp:  # (read once, as LAMMPS starts)
            paths = write_inputs(wide, Path(tmp), standalone=False, numerics=numerics, copies=self.copies)
            self.lmp = new_instance()
            self.lmp.file(str(paths["input"]))
        self.lmp.command("run 0 post no")
        self.array = AtomArrays(self.lmp)
        ids = np.asarray(self.lmp.numpy.extract_atom("id")).astype(int)
        local = np.argsort(ids)  # local index of atom ID i + 1
        _, free_ids, fixed_ids = layout(scene.N)
        rows = np.arange(self.copies)[:, None] * (2 * (scene.N + 3))
        self.free = local[rows + free_ids[None, :]]  # (copy, free node): local index
        self.fixed = local[rows + fixed_ids[None, :]].ravel()
        self.strain = None  # the (D, eps) whose end beads are in place
        self.lock = threading.Lock()

    def close(self):
        try:
            self.lmp.close()
        except Exception:  # pragma: no cover
            pass


_COPIES: dict = {}
KEEP_COPIES = 8


def copies_of(scene: Scene, numerics: Numerics) -> Copies:
    """The pair's :class:`Copies` (one per pair and process, the last KEEP_COPIES kept)."""
    key = (scene.t, scene.T, scene.N, scene.Ec)
    batch = _COPIES.pop(key, None)
    if batch is None:
        batch = Copies(scene, numerics)
    _COPIES[key] = batch
    while len(_COPIES) > KEEP_COPIES:
        _COPIES.pop(next(iter(_COPIES))).close()
    return batch


def forget_copies():
    """Close the copies kept in this process (for timed searches from nothing)."""
    while _COPIES:
        _COPIES.popitem()[1].close()

"""Exceptions raised by beadchain.

Every error a user can cause or meet carries a message that names what went
wrong and what to change; the CLI prints it without a traceback.
"""


class BeadchainError(Exception):
    """Base class of all beadchain errors."""


class ParameterError(BeadchainError, ValueError):
    """A scene or protocol parameter is out of its valid range."""

    def __init__(self, name: str, value, valid: str):
        self.name = name
        self.value = value
        self.valid = valid
        super().__init__(f"invalid {name} = {value!r}: {valid}")


class LammpsUnavailableError(BeadchainError, RuntimeError):
    """The LAMMPS library (or its libmpi) cannot be loaded."""


class SimulationError(BeadchainError, RuntimeError):
    """A LAMMPS run failed or produced unphysical numbers (blow-up, NaN, ...)."""


class BudgetExceededError(SimulationError):
    """A run hit its step or wall-time budget before its outcome was decided."""


class ContactRegimeError(SimulationError):
    """The beams touched before the thin beam buckled: D is so close to the overlap distance
    (t+T)/2 that the outcome is set by contact between straight beams, which the model does
    not define (measured: it changes with the timestep)."""


class SearchError(BeadchainError, RuntimeError):
    """A D* search cannot produce a clean number (no clean thick->thin switch, ...)."""


class UncleanSwitchError(SearchError):
    """The outcomes switch more than once with D (thick, thin, thick, ...) at these settings."""

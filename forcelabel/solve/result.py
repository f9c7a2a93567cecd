"""What a force solve hands back, whichever method made it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
"""IPOPT statuses that count as converged (the force stage reports the same names)."""


@dataclass
class SolveResult:
    """The solved coefficients of one sequence, and how the solve went.

    Attributes
    ----------
    coeff : (T, C, 4) ``(κ, δ, ρ, μ)`` of every point (groups as in
        :mod:`forcelabel.solve.problem`); the forces are the law's at these coefficients
        (:func:`forcelabel.contact_law.evaluate`).
    status : per window (``nlp``) or per frame block (``force_first``), the solver's status.
    iterations : per window or block, a retry's included. retried : windows solved again.
    converged : every window or frame succeeded. wall_s : solve time (s). build_s : solver
        build (s).
    method : which method made it (``[solver] method``).
    forces_N : (T, C, 3) the forces the solve settled (force on the human for scene and hand
        points, on the object for object–scene points; world, N), for ``force_first``: the
        law at ``coeff`` gives them back (its misfit is reported in the labels' meta). None
        for ``nlp``, whose forces are the law's by construction.
    failed_frames : frames whose QP did not succeed (``force_first``).
    """

    coeff: np.ndarray
    status: list[str] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    converged: bool = True
    wall_s: float = 0.0
    build_s: float = 0.0
    retried: list[int] = field(default_factory=list)
    method: str = "nlp"
    forces_N: np.ndarray | None = None
    failed_frames: list[int] = field(default_factory=list)

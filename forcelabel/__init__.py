"""forcelabel: physically consistent force labels for human–object–scene motion capture.

Stages, one module each: ``sequence`` (read ``seq.npz``) → ``body`` (Pinocchio model of the SMPL
body) → ``kinematics`` (q, v, a on the manifold) → ``dynamics`` (inverse dynamics, COM, point
Jacobians in the label layout).
"""

__version__ = "0.1.0"

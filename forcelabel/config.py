"""Every setting of a labelling run in one typed object, loadable from TOML.

A TOML file has one table per section, each optional; unknown sections or keys are errors (a
typo must not silently fall back to a default)::

    [filter]          # bandwidth, Hz (default 3.54: 11 frames at 30 fps, ~0.36 s at any rate)
    cutoff_hz = 5.54  # or window_frames = 11: whole frames at every rate (not both)
    poly_order = 4

    [contact_law]
    model = "interphys"
    d0_m = 0.01       # e.g. a capture whose feet float up to 1 cm

    [solver]          # weights, bounds, windows and IPOPT options (see SolverConfig)
    window_frames = 60
    [solver.ipopt]
    max_iter = 200

Option tables merge over their defaults. ``[solver.ipopt]``, ``[solver.retry_ipopt]`` and
``[solver.qp_options]`` name only the options they change: ``[solver.ipopt] max_iter = 50``
keeps every other default IPOPT option (the tuned ``mu_init``, the warm start, METIS ordering)
and sets ``max_iter``. A default option is undone by giving it IPOPT's own default value (e.g.
``mumps_pivot_order = 7``, ``warm_start_init_point = "no"``). The retry's options are then laid
over ``ipopt``'s (:attr:`SolverConfig.retry_options`); a retry whose options come out the same
as ``ipopt``'s would repeat the same solve and is not made, so
``[solver.retry_ipopt] mu_init = 1e-8`` (``ipopt``'s own) turns the retry off.

Every configuration object is immutable and hashable: the sections are frozen dataclasses
and an option table is an :class:`Options` (a read-only mapping that compares equal to the
plain dict of its items), so a configuration can key a cache itself (the solvers of
:mod:`forcelabel.solve` are cached on it). ``from_dict``/``from_toml`` take plain dicts and
``to_dict`` gives plain dicts (JSON-ready).

Where the classes live: every class of the run configuration (:class:`FilterConfig`,
:class:`ContactLawConfig`, :class:`SolverConfig`, :class:`Config`, :class:`Options`) and the
vocabularies they validate against (:data:`COEFFICIENTS`, :data:`CONTACT_MODELS`, ...) are
defined here, each section with the same interface (frozen, hashable, ``from_dict`` refusing
unknown keys, ``to_dict``, errors that name ``[section]`` and key). This module imports no other
part of the package but :mod:`forcelabel.filter_window` (the filter's window at a frame rate,
numpy and scipy only; it imports :mod:`forcelabel.errors`) and :mod:`forcelabel.layout` (the
named layouts, :data:`CONTACT_GROUPS`; it imports nothing), so nothing it imports imports it
back; the modules that use the classes re-export them (``from forcelabel.contact_law import
ContactLawConfig`` and ``from forcelabel.kinematics import FilterConfig`` keep working).

The whole configuration is written into every output (``to_dict``), and its hash identifies
the labels it produced.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from forcelabel.filter_window import DEFAULT_CUTOFF_HZ, FilterWindow, _span_for_cutoff
from forcelabel.layout import CONTACT_GROUPS

SOLVE_METHODS = ("force_first", "nlp")
"""The force solve's methods (:attr:`SolverConfig.method`)."""
JOINT_TORQUE_WEIGHT = {"force_first": 3e-2, "nlp": 1e-3}
"""Each method's default ``w_joint_torque`` (docs/decisions.md#joint-torque-weight)."""

CONTACT_MODELS = ("interphys", "physpt")
COEFFICIENTS = ("kappa", "delta", "rho", "mu")
"""The coefficients of a point, in their order in a row of ``A`` or ``B``."""
KINETIC_GATES = ("hand", "all", "none")
SCENE_FRICTION_SOURCES = ("required_force", "point_acceleration")
"""Static-friction direction source of the human–scene points (see :class:`ContactLawConfig`)."""


def dataclass_from_dict(cls, values: Mapping, section: str):
    """``cls(**values)`` for a config dataclass, refusing keys it does not have."""
    if not isinstance(values, Mapping):
        raise ValueError(f"config [{section}]: must be a table of keys, got {values!r}")
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"config [{section}]: unknown key(s) {unknown}; known: {sorted(known)}")
    return cls(**values)


def _frozen_value(value, where: str):
    """An option value as an immutable, hashable one: tables → :class:`Options`, arrays →
    tuples; strings, booleans and numbers as they are."""
    if isinstance(value, (str, bool, numbers.Number)):
        return value
    if isinstance(value, Mapping):
        return Options(value, where)
    if isinstance(value, (list, tuple)):
        return tuple(_frozen_value(v, f"{where}[{i}]") for i, v in enumerate(value))
    raise ValueError(
        f"config [{where}]: an option must be a string, number, boolean, array or table, "
        f"got {value!r} ({type(value).__name__})"
    )


def _plain_value(value):
    """The inverse of :func:`_frozen_value`: plain dicts and lists."""
    if isinstance(value, Options):
        return value.to_dict()
    if isinstance(value, tuple):
        return [_plain_value(v) for v in value]
    return value


class Options(Mapping):
    """A read-only, hashable table of solver options (IPOPT's, the QP solver's).

    Built from any mapping of option names (strings) to strings, numbers, booleans, arrays or
    tables (kept as nested :class:`Options` and tuples); equal to a plain dict with the same
    items (in any order), and hashed on them. ``to_dict`` gives the plain dict back, in the
    order the options were given; :meth:`merged` lays other options over these.
    """

    __slots__ = ("_items", "_hash")

    def __init__(self, values: Mapping | None = None, section: str = "options"):
        values = {} if values is None else values
        if not isinstance(values, Mapping):
            raise ValueError(f"config [{section}]: must be a table of options, got {values!r}")
        items = {}
        for key, value in values.items():
            if not isinstance(key, str):
                raise ValueError(f"config [{section}]: option names are strings, got {key!r}")
            items[key] = _frozen_value(value, f"{section}.{key}")
        object.__setattr__(self, "_items", items)
        object.__setattr__(self, "_hash", None)

    def __getitem__(self, key: str):
        return self._items[key]

    def __iter__(self):
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __eq__(self, other) -> bool:
        if isinstance(other, Options):
            return self._items == other._items
        if isinstance(other, Mapping):
            try:
                return self._items == Options(other)._items
            except ValueError:  # a value no option can have
                return False
        return NotImplemented

    def __hash__(self) -> int:
        if self._hash is None:
            object.__setattr__(self, "_hash", hash(frozenset(self._items.items())))
        return self._hash

    def __setattr__(self, name, value):
        raise AttributeError(f"{type(self).__name__} is immutable")

    def __repr__(self) -> str:
        return f"Options({self.to_dict()!r})"

    def __reduce__(self):
        return (Options, (self.to_dict(),))

    def to_dict(self) -> dict:
        """The options as a plain (JSON-ready) dict."""
        return {key: _plain_value(value) for key, value in self._items.items()}

    def merged(self, over: Mapping, section: str = "options") -> Options:
        """These options with ``over``'s laid over them (``over`` wins)."""
        over = over if isinstance(over, Options) else Options(over, section)
        if not over:
            return self
        return Options({**self._items, **over._items}, section)


def section_dict(section) -> dict:
    """Plain JSON-ready values of a config section (a dataclass): option tables as dicts,
    tuples as tuples (as :func:`dataclasses.asdict` gives them)."""
    return {f.name: _section_value(getattr(section, f.name)) for f in dataclasses.fields(section)}


def _section_value(value):
    if isinstance(value, Options):
        return value.to_dict()
    if isinstance(value, tuple):
        return tuple(_section_value(v) for v in value)
    if isinstance(value, list):
        return [_section_value(v) for v in value]
    if isinstance(value, dict):
        return {k: _section_value(v) for k, v in value.items()}
    return value


@dataclass(frozen=True)
class FilterConfig:
    """Smoothing/differentiation filter (see :mod:`forcelabel.kinematics`).

    Give the bandwidth ``cutoff_hz`` (the default) or a fixed ``window_frames``, not both.

    Attributes
    ----------
    window_frames : odd number of frames N of each local fit at every frame rate (N ≥ 3);
        default None: derived from ``cutoff_hz`` and the sequence's rate.
    poly_order : degree d of the local polynomial (≥ 2 so accelerations exist).
    cutoff_hz : frequency the centred fit passes at half amplitude, Hz; default (None and no
        ``window_frames``): :data:`DEFAULT_CUTOFF_HZ`, 3.54 Hz = 11 frames at 30 fps.

    The default filter is one bandwidth at every rate, ``window_frames`` whole frames at every
    rate:

    >>> w = FilterConfig().window(30.0).describe()
    >>> w["window_frames"], w["poly_order"], round(w["cutoff_hz"], 2)
    (11, 2, 3.54)
    >>> w = FilterConfig().window(60.0).describe()
    >>> w["window_frames"], round(w["window_span_frames"], 2), round(w["window_s"], 3)
    (23, 21.46, 0.358)
    >>> FilterConfig(window_frames=11).window(120.0).describe()["window_s"] < 0.1
    True
    """

    window_frames: int | None = None
    poly_order: int = 2
    cutoff_hz: float | None = None

    def __post_init__(self) -> None:
        def is_int(x):
            return isinstance(x, (int, np.integer)) and not isinstance(x, bool)

        if not is_int(self.poly_order) or self.poly_order < 2:
            raise ValueError(
                f"config [filter]: poly_order must be an integer >= 2, got {self.poly_order!r}"
            )
        if self.window_frames is not None:
            if self.cutoff_hz is not None:
                raise ValueError(
                    "config [filter]: give window_frames or cutoff_hz, not both "
                    f"(got window_frames = {self.window_frames}, cutoff_hz = {self.cutoff_hz})"
                )
            if (
                not is_int(self.window_frames)
                or self.window_frames % 2 != 1
                or self.window_frames < 3
            ):
                raise ValueError(
                    "config [filter]: window_frames must be an odd integer >= 3, "
                    f"got {self.window_frames!r}"
                )
            if not self.poly_order < self.window_frames:
                raise ValueError(
                    "config [filter]: poly_order must be in [2, window_frames), "
                    f"got {self.poly_order}"
                )
            return
        if self.cutoff_hz is None:
            object.__setattr__(self, "cutoff_hz", DEFAULT_CUTOFF_HZ)
        c = self.cutoff_hz
        if isinstance(c, bool) or not isinstance(c, (int, float)) or not np.isfinite(c) or c <= 0:
            raise ValueError(
                f"config [filter]: cutoff_hz must be a positive number (Hz), got {c!r}"
            )
        object.__setattr__(self, "cutoff_hz", float(c))

    def window(self, fps_hz: float) -> FilterWindow:
        """The window this filter uses at ``fps_hz`` (frames/s): frames, span, weights."""
        fps_hz = float(fps_hz)
        if self.window_frames is not None:
            return FilterWindow(float(self.window_frames), self.poly_order, fps_hz)
        return FilterWindow(_span_for_cutoff(self.cutoff_hz, self.poly_order, fps_hz),
                            self.poly_order, fps_hz)  # fmt: skip

    def to_dict(self) -> dict:
        """Plain JSON-ready values (written into every output)."""
        return section_dict(self)

    @classmethod
    def from_dict(cls, values: Mapping) -> FilterConfig:
        """Build from a mapping (e.g. a TOML table); unknown keys are an error."""
        return dataclass_from_dict(cls, values, "filter")


@dataclass(frozen=True)
class ContactLawConfig:
    """Hyper-parameters of the contact force law (the paper leaves them open).

    Attributes
    ----------
    model : ``"interphys"`` (the paper's law) or ``"physpt"`` (the ablation's).
    d0_m : contact buffer: the spring's rest offset above the surface and the distance gate's
        centre, m. A point floating more than ``d0`` above a surface it rests on cannot carry
        weight (the spring would pull). A constant float over the ground is calibrated away
        (``ground_calibration_m``), and so is a planted foot or seat part floating by up
        to 15 mm in a frame (``rest_calibration_m``); raise ``d0`` for captures whose
        contact heights wander by more than it while the part moves. 5 mm: less force on a
        lifted foot than 10 mm, and better torques (docs/decisions.md#contact-buffer).
    d1_m : penetration depth at which the deep-penetration gate is half closed, m.
    alpha_per_m : sharpness of the distance gate, 1/m; 500 → the gate goes from 0.99 to 0.01
        over 2 cm around ``d0``.
    beta_per_m : sharpness of the deep-penetration gate, 1/m.
    gamma_s_per_m : sharpness of the static-friction fade in sliding speed, s/m (it
        multiplies a speed, ``h(−γ (‖ṗ̃‖ − v0))``, so its unit is 1/(m/s)); 100 → fades from
        0.99 to 0.01 over 9 cm/s around ``v0``.
    v0_mps : sliding speed at which static friction is half faded, m/s.
    eps : regulariser of every norm that divides (units of the vector: m, m/s or m/s²),
        except the friction source's.
    kinetic_gate : which contacts gate kinetic friction by ``1 − h_s`` (ours, see the module
        docstring): ``"hand"`` (hand–object contacts only; default), ``"all"``, or ``"none"``
        (the paper's form everywhere).
    eps_source : regulariser of ``‖s∥‖`` in ``d∥ = s∥ / ‖s∥‖``, m/s². Below it the static
        friction fades in proportion (``d∥ ≈ s∥ / eps_source``): a planted foot's acceleration
        is mocap noise, and a direction taken from noise would make the solve chase it.
    scene_friction_source : the static-friction source ``s`` of the human–scene points:
        ``"required_force"`` (ours; default) the body's ``a_com − g``,
        :func:`body_friction_source`, or ``"point_acceleration"`` (the paper's) the point's
        acceleration. A planted foot does not accelerate: its ``p̈`` is capture noise, so the
        paper's form leaves the ground almost no static friction
        (docs/decisions.md#scene-friction-source).
    ground_calibration_m : the most the static scene is moved, m, to where the sequence's
        planted points on the ground plane rest
        (:func:`forcelabel.contact_geometry.planted_ground_height_m`, ``ground_offset_within``; 0
        turns it off). A
        capture whose feet float by more than ``d0`` would otherwise leave the ground unable
        to carry the body. The offset is the capture's height error, so the **whole** scene
        moves by it, the plane and any scene mesh or voxel grid alike
        (:meth:`forcelabel.geometry.scene.Scene.shifted`; moving the plane alone would leave
        a seat under a seated capture's buttocks). Only planted points nearest the plane count
        (not soles on a step or a platform); seated with the feet on the floor, the feet are
        the lowest of them (docs/decisions.md#ground-calibration). Under the floor the limit is
        ``sink_calibration_m`` if larger: feet sunk into the floor stand on it.
    hand_calibration_m : the most a hand's grasped surface is moved out to it, m
        (:func:`forcelabel.contact_geometry.grasp_gap_m`; 0 turns it off). Per hand, the
        median gap between its nearest point and the object over the frames where the object
        is carried (no object point within ``d0`` of the scene) and the hand is within this
        of it, in at least half of them; the object's surface at that hand's points is then
        moved out by the gap (a capture's hand pose or object mesh off by it). A hand floating
        more than ``d0`` off a carried box can push on it only through the gate's tail, and
        18 mm off it could not hold it (docs/decisions.md#hand-calibration).
    object_calibration_m : the most an object's scene surface is moved out to it, m
        (:func:`forcelabel.contact_geometry.object_rest_gap_m`; 0 turns it off). The median
        height of the object's lowest point over the frames (at least half a second of them)
        where it is within this of the scene and not rising or sinking: the object's scene
        surface is then moved out by it in every frame. A pushed box registered 5 mm over the
        floor otherwise hung from the hands: hand force off by its whole weight, ground force
        by 11–27 % BW (docs/decisions.md#object-calibration).
    rest_calibration_m : the most the scene's surface is moved out to a body part resting on
        it, per part and frame, m (:func:`forcelabel.contact_geometry.resting_gaps_m`; 0 turns
        it off). After the ground calibration, a foot, the buttocks or a thigh that floats
        above the scene while planted (slower than ``v0``) is given its lowest point at
        ``[solver] touch_tolerance_m``, its other points moved alike (a sole: see
        ``rest_pitch_rad``); the move fades out
        between this and twice it. A capture whose contacts drift by a few mm each on its own
        (a floor plane registered 2° off, joint errors that wander) otherwise left a floating
        foot unable to carry the body: the weight went unexplained or through a squeeze of a
        carried object (docs/decisions.md#rest-calibration). A foot held still above the
        floor within this is loaded like one resting on it.
    rest_pitch_rad : the largest pitch of a planted sole taken for a capture error, rad
        (default 0.05, 2.9°; fading out by twice it; 0 turns it off): the surface is moved
        out to the highest line under the sole along its long axis, so a sole whose heel (or
        ball) a pose error lifted a few mm rests on both ends, not on its lowest point only;
        a point moving faster than ``v0`` is not pitched down. Joint errors that wander
        pitched the soles by up to 2.4° (heels 5–9 mm up) and doubled the torque error; a
        heel raised on purpose (a deep squat, reaching up) is pitched 6° and more and keeps
        its height (docs/decisions.md#sole-pitch). A heel held still within this pitch, the
        ball planted, is loaded like a flat foot.
    sink_calibration_m : the most the scene's surface is moved in to a resting part sunk into
        it, per part and frame, m (default 0.1; fading out by twice it; 0 turns it off). A
        foot, the buttocks or a thigh whose lowest point is deeper than the deep-penetration
        gate's open range (``d1 − 4 / β``, 22 mm at the defaults) is in contact whatever its
        speed; the surface moves in to it so that the gate stays open. A person sunk 4 cm
        into a seat (a soft cushion, a seat registered too high) or a capture 4–10 cm under
        the floor otherwise lost the contact: the root kept 1–100 % BW
        (docs/decisions.md#sink-calibration).
    object_scene_mu : a known Coulomb friction coefficient between the object and the static
        scene (dimensionless, ≥ 0; None: unknown, the default). A sequence's own
        ``obj_scene_friction`` wins over it. Given, the object–scene points obey Coulomb's
        law in the force-first solve (:mod:`forcelabel.solve.force_stage`): where the object
        slides (faster than ``object_scene_slide_mps`` as a whole) a sliding point's
        friction is μ × its normal force along the law's kinetic direction (against the
        sliding velocity), from ``r`` μ × it below twice that speed; where it sticks, at most
        μ × it. It settles what the motion leaves open in a push: how much of the push the
        floor's friction takes (issue #9).
    object_scene_slide_mps : with ``object_scene_mu``, the tangential speed above which an
        object slides, m/s (its touching points' mean velocity, and each point's own);
        between it and twice it the object slides "slowly": ``r`` from 0 to 1
        (:func:`forcelabel.contact_geometry.slide_ramp`). Below it the speed is too close to
        capture noise for a direction: a still box under capture jitter moves at a few mm/s,
        and at over 1 cm/s at a sequence's ends (docs/decisions.md#object-scene-slide-speed).

    The sharpnesses' units, from the widths over which the gates go from 0.99 to 0.01 (the
    logistic's argument ``±ln 99``): ``α`` in 1/m over a distance, ``γ`` in s/m over a speed.

    >>> import math
    >>> cfg = ContactLawConfig()
    >>> round(2 * math.log(99) / cfg.alpha_per_m, 4)  # m, around d0
    0.0184
    >>> round(2 * math.log(99) / cfg.gamma_s_per_m, 3)  # m/s, around v0
    0.092
    """

    model: str = "interphys"
    d0_m: float = 0.005
    d1_m: float = 0.03
    alpha_per_m: float = 500.0
    beta_per_m: float = 500.0
    gamma_s_per_m: float = 100.0
    v0_mps: float = 0.05
    eps: float = 1e-4
    eps_source: float = 0.05
    kinetic_gate: str = "hand"
    scene_friction_source: str = "required_force"
    ground_calibration_m: float = 0.02
    hand_calibration_m: float = 0.02
    object_calibration_m: float = 0.02
    rest_calibration_m: float = 0.015
    rest_pitch_rad: float = 0.05
    sink_calibration_m: float = 0.1
    object_scene_mu: float | None = None
    object_scene_slide_mps: float = 0.01

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.type == "float" and (
                isinstance(value, bool) or not isinstance(value, numbers.Real)
            ):
                raise ValueError(f"contact law: {f.name} must be a number, got {value!r}")
        if self.scene_friction_source not in SCENE_FRICTION_SOURCES:
            raise ValueError(
                f"contact law: scene_friction_source must be one of {SCENE_FRICTION_SOURCES}, "
                f"got {self.scene_friction_source!r}"
            )
        if self.kinetic_gate not in KINETIC_GATES:
            raise ValueError(
                f"contact law: kinetic_gate must be one of {KINETIC_GATES}, "
                f"got {self.kinetic_gate!r}"
            )
        if self.model not in CONTACT_MODELS:
            raise ValueError(f"contact model must be one of {CONTACT_MODELS}, got {self.model!r}")
        for name in ("alpha_per_m", "beta_per_m", "gamma_s_per_m", "eps", "eps_source"):
            if not getattr(self, name) > 0:
                raise ValueError(f"contact law: {name} must be > 0, got {getattr(self, name)}")
        mu = self.object_scene_mu
        if mu is not None and not (isinstance(mu, (int, float)) and np.isfinite(mu) and mu >= 0):
            raise ValueError(f"contact law: object_scene_mu must be a number >= 0, got {mu!r}")
        for name in ("d0_m", "d1_m", "v0_mps", "ground_calibration_m", "hand_calibration_m",
                     "object_calibration_m", "rest_calibration_m", "rest_pitch_rad",
                     "sink_calibration_m", "object_scene_slide_mps"):  # fmt: skip
            if not getattr(self, name) >= 0:
                raise ValueError(f"contact law: {name} must be >= 0, got {getattr(self, name)}")

    def gates_kinetic(self, group: str) -> bool:
        """Whether kinetic friction is gated by sliding for points of ``group``."""
        if group not in CONTACT_GROUPS:
            raise ValueError(f"contact group must be one of {CONTACT_GROUPS}, got {group!r}")
        return self.kinetic_gate == "all" or (self.kinetic_gate == "hand" and group == "hand")

    def to_dict(self) -> dict:
        """Plain JSON-ready values (written into every output)."""
        return section_dict(self)

    @classmethod
    def from_dict(cls, values: dict) -> ContactLawConfig:
        """Build from a mapping (e.g. a TOML table); unknown keys are an error."""
        return dataclass_from_dict(cls, values, "contact_law")


DEFAULT_IPOPT = Options(
    {
        "max_iter": 200,
        "tol": 1e-6,
        "print_level": 0,
        "sb": "yes",
        "mumps_pivot_order": 5,
        "warm_start_init_point": "yes",
        "mu_init": 1e-8,
        "warm_start_bound_push": 1e-6,
        "warm_start_mult_bound_push": 1e-6,
    },
    "solver.ipopt",
)
"""The NLP's IPOPT options (see :attr:`SolverConfig.ipopt`); ``[solver.ipopt]`` merges over them."""
DEFAULT_RETRY_IPOPT = Options({"mu_init": 1e-4}, "solver.retry_ipopt")
"""The retry's options over ``ipopt`` (see :attr:`SolverConfig.retry_ipopt`)."""
DEFAULT_QP_OPTIONS = Options({}, "solver.qp_options")
"""The force-first QP solver's options (none: the plugin's own defaults)."""
OPTION_DEFAULTS = {
    "qp_options": DEFAULT_QP_OPTIONS,
    "ipopt": DEFAULT_IPOPT,
    "retry_ipopt": DEFAULT_RETRY_IPOPT,
}
"""The option tables of :class:`SolverConfig` and the defaults a configuration's merge over."""


@dataclass(frozen=True)
class SolverConfig:
    """Weights, bounds, windows and IPOPT options of the force solve.

    Attributes
    ----------
    method : ``"force_first"`` (default): per frame, a convex QP over the forces the law can
        make, then the coefficients from the forces (:mod:`forcelabel.solve.force_stage`);
        ``"nlp"``: the windowed IPOPT NLP with the law substituted
        (:mod:`forcelabel.solve.nlp`). Both use the weights, priors and bounds below; the
        windows, smoothness, ``first_start`` and IPOPT options are the NLP's only.
    coefficient_min : lower bounds of ``(κ, δ, ρ, μ)`` as multiples of their priors (κ, δ > 0
        as the paper has them); also the canonical coefficients of a point that makes no
        force (``force_first``).
    coefficient_max : upper bounds of ``(κ, δ, ρ)`` as multiples of their priors (μ's is
        ``mu_max``): κ, δ 50 × (κ ≤ 10⁶ N/m: 5 kN at 5 mm), ρ 200 × (2·10⁵ N/m): palms that a
        capture puts off the box hold it by static friction alone, through a small gate
        (docs/decisions.md#coefficient-bounds).
    max_grip_bw : the most each hand's contact points push on the object together (their
        summed normal force), as a fraction of body weight (``force_first``): a person's grip
        or two-handed squeeze. Without it, capture noise that the law can only follow with
        kinetic friction (a hand "sliding" on the box at noise speeds above ``v0``) is
        followed with kilonewtons of squeeze; with it, the rest stays in the object's
        residual. 0.5 × body weight is a strong grip (about 370 N at 75 kg).
    hand_object_mu : with a known object–scene friction (``[contact_law] object_scene_mu``
        or a sequence's ``obj_scene_friction``), the friction cone of the hand points in the
        frames where the object rests on the scene: their friction ≤ this × their normal
        force (``force_first``). The law's static friction does not scale with the normal
        force, so palms on the back of a pushed box could carry its weight by friction alone
        and spare the floor's μ N. 0.5: skin on dry wood, cardboard or plastic (about 0.3–0.8);
        see docs/decisions.md#hand-friction-cone.
    qp_solver, qp_options : the convex solver of ``force_first`` (a CasADi ``conic`` plugin;
        DAQP, a dual active-set solver, is exact on these small dense QPs, where the others
        tried were not: docs/decisions.md#qp-solver) and its options (merged over
        :data:`DEFAULT_QP_OPTIONS`, none).
    window_frames : frames per solve window (one built solver serves every window).
    window_overlap : frames shared by consecutive windows (the later window's values win
        past the overlap's middle). 20/2: the fastest measured, the same forces
        (docs/decisions.md#windows).
    w_root_force : weight of the root residual force (normalised by body weight).
    w_root_torque : weight of the root residual torque (by body weight × 1 m).
    w_object : weight of the object's residual force (by the object's weight).
    w_object_torque : weight of the object's residual torque (by the object's weight × 1 m).
        An object's torque comes from its captured rotation, twice differentiated: the
        noisiest quantity of a capture. Held strictly, the hands follow that noise by
        squeezing (they make a torque on the box only with unequal pushes from opposite
        sides). 0.01, not the force's 1e3: docs/decisions.md#object-torque-weight.
    w_joint_torque : weight of the joint torques' size (by body weight × 1 m): minimum joint
        effort, the criterion that settles what the root and object equations leave free (a
        squeeze between the hands, the split between the feet or between seat and feet). The
        force-first QP is solved exactly, so this term decides there even though it is tiny
        next to the residuals'; for the NLP it is below IPOPT's ``tol`` (see ``ipopt``).
        None (the default) takes the method's, :data:`JOINT_TORQUE_WEIGHT`: 3e-2 for
        ``force_first``, where effort rather than the coefficient prior then settles how
        each foot's load spreads over a sole whose pose is a few degrees off; 1e-3 for the
        NLP (docs/decisions.md#joint-torque-weight). It is resolved when the table is made,
        so ``dataclasses.replace(solver, method=...)`` keeps the old method's weight unless
        ``w_joint_torque=None`` is passed too.
    w_hand_force : weight of the hand–object forces' size (by body weight; ``force_first``):
        a person applies no more force to an object than its motion needs. Joint effort alone
        does not see a force along a straight arm, so it let the fingertips on the top of a
        pushed box lean on it (pressing down spares the legs); under pose jitter the hands and
        the object traded forces that only smoothed the human's noisy joint torques (a box
        dragged by a side grasp, resting: lifted 27 N for one frame). 3:
        docs/decisions.md#hand-force-weight.
    w_smooth : weight of the coefficients' frame-to-frame change (coefficients / priors).
    smooth_coefficients : which coefficients that change is penalised for (names from
        ``kappa, delta, rho, mu``). Each one couples every point's variable across frames, and
        that coupling sizes IPOPT's factorisation. κ only: docs/decisions.md#smoothed-coefficients.
    w_prior : weight of the coefficients' distance from their priors (coefficients / priors).
        In ``force_first`` it is also the law's own distance dependence: a point near the end
        of the gate needs a stiffer spring for the same force, so it is loaded last (down to
        ``touch_tolerance_m``). For the NLP the residual weights must dominate it
        (docs/decisions.md#prior-weight).
    touch_tolerance_m : m, ``force_first``: how close to a surface (or how far in) a point
        counts as touching it for the prior, which spreads the load of such points evenly
        instead of in proportion to their compression. Below a capture's accuracy a point's
        depth is noise: a symmetric sitting with one thigh 0.9 mm in the seat and the other
        1.1 mm above it loaded them 16 and 6.5 % BW. 2 mm (the table's strongest jitter is
        1.5 mm): docs/decisions.md#touch-tolerance. Must be below ``[contact_law] d0_m``.
    kappa_prior, delta_prior, rho_prior, mu_prior : prior (and scaling) of each coefficient.
    prior_target : where the prior term pulls each coefficient ``(κ, δ, ρ, μ)``, as a multiple
        of its prior (the priors stay the variables' scales); NLP only (``force_first``
        pulls to the lower bounds and refuses another target). By default every coefficient is
        pulled to 0, so a force exists only where the motion needs it: at its prior a
        coefficient makes a force at a touching point that is cheaper for the solve to keep
        than the joint torques of carrying it (docs/decisions.md#prior-target).
    mu_max : upper bound of μ.
    first_start : where the first window starts, every coefficient as a multiple of its
        prior (later windows start from the previous one); 0.1: docs/decisions.md#first-start.
    expand : expand the window NLP's cost, constraints and their derivatives to CasADi SX
        (the Hessian is built per frame either way, see :mod:`forcelabel.solve`); off: no
        faster evaluations, a slower build (docs/decisions.md#nlp-structure).
    ipopt : IPOPT options (:data:`DEFAULT_IPOPT`; a configuration's options merge over them,
        see the module docstring), passed to IPOPT unchanged. ``mumps_pivot_order = 5``
        (METIS), the fastest ordering. Warm-start options with a tiny ``mu_init`` (1e-8): every
        window starts near its solution (its first frames the previous window's, the rest the
        last solved frame's coefficients with forces and residuals made consistent with them,
        :meth:`forcelabel.solve.WindowSolver.consistent`). The joint-torque term is tiny next
        to IPOPT's ``tol``; ``obj_scaling_factor = 10`` resolves it further, at up to twice the
        solve time (docs/decisions.md#ipopt-options).
    retry_ipopt : options over ``ipopt`` for a second solve of a window that did not
        converge (from the same start; kept if it converges; :attr:`retry_options`). Its
        defaults (:data:`DEFAULT_RETRY_IPOPT`) merge like ``ipopt``'s; options that leave
        ``ipopt`` as it is (e.g. ``mu_init = 1e-8``) turn the retry off. ``mu_init = 1e-4``
        rescues the rare window that stops at the iteration limit (docs/decisions.md#ipopt-options).
    """

    method: str = "force_first"
    coefficient_min: tuple = (1e-6, 1e-6, 0.0, 0.0)
    coefficient_max: tuple = (50.0, 50.0, 200.0)
    max_grip_bw: float = 0.5
    hand_object_mu: float = 0.5
    qp_solver: str = "daqp"
    qp_options: Options = DEFAULT_QP_OPTIONS
    window_frames: int = 20
    window_overlap: int = 2
    w_root_force: float = 1e3
    w_root_torque: float = 1e3
    w_object: float = 1e3
    w_object_torque: float = 0.01
    w_joint_torque: float | None = None
    w_hand_force: float = 3.0
    w_smooth: float = 1e-3
    smooth_coefficients: tuple = ("kappa",)
    w_prior: float = 1e-5
    touch_tolerance_m: float = 0.002
    kappa_prior: float = 2.0e4
    delta_prior: float = 2.0e2
    rho_prior: float = 1.0e3
    mu_prior: float = 0.5
    mu_max: float = 2.0
    prior_target: tuple = (0.0, 0.0, 0.0, 0.0)
    first_start: float = 0.1
    expand: bool = False
    ipopt: Options = DEFAULT_IPOPT
    retry_ipopt: Options = DEFAULT_RETRY_IPOPT

    def __post_init__(self) -> None:
        for name, defaults in OPTION_DEFAULTS.items():  # user options over the defaults
            values = getattr(self, name)
            if not isinstance(values, Mapping):
                raise ValueError(
                    f"config [solver]: {name} must be a table of options, got {values!r}"
                )
            object.__setattr__(self, name, defaults.merged(values, f"solver.{name}"))
        if self.method not in SOLVE_METHODS:
            raise ValueError(
                f"config [solver]: method must be one of {SOLVE_METHODS}, got {self.method!r}"
            )
        if self.w_joint_torque is None:
            object.__setattr__(self, "w_joint_torque", JOINT_TORQUE_WEIGHT[self.method])
        if not float(self.w_hand_force) >= 0:
            raise ValueError(
                f"config [solver]: w_hand_force must be >= 0, got {self.w_hand_force!r}"
            )
        if not float(self.touch_tolerance_m) >= 0:
            raise ValueError(
                f"config [solver]: touch_tolerance_m must be >= 0, got {self.touch_tolerance_m!r}"
            )
        if not float(self.hand_object_mu) >= 0:
            raise ValueError(
                f"config [solver]: hand_object_mu must be >= 0, got {self.hand_object_mu!r}"
            )
        if self.method == "force_first" and any(float(v) != 0.0 for v in self.prior_target):
            raise ValueError(
                'config [solver]: prior_target is the NLP\'s (method = "nlp"); the force-first '
                "solve pulls every coefficient to its lower bound, got "
                f"{list(self.prior_target)}"
            )
        low, high = (
            tuple(float(v) for v in self.coefficient_min),
            tuple(float(v) for v in self.coefficient_max),
        )
        if len(low) != 4 or len(high) != 3 or min(low) < 0 or low[0] <= 0 or low[1] <= 0:
            raise ValueError(
                "config [solver]: coefficient_min must be 4 numbers >= 0 (κ and δ > 0) and "
                f"coefficient_max 3 numbers, got {list(low)}, {list(high)}"
            )
        if any(h <= lo for h, lo in zip(high, low)):
            raise ValueError("config [solver]: coefficient_max must exceed coefficient_min")
        object.__setattr__(self, "coefficient_min", low)
        object.__setattr__(self, "coefficient_max", high)
        smoothed = tuple(self.smooth_coefficients)
        unknown = sorted(set(smoothed) - set(COEFFICIENTS))
        if unknown or len(set(smoothed)) != len(smoothed):
            raise ValueError(
                f"config [solver]: smooth_coefficients must be distinct names from {COEFFICIENTS}, "
                f"got {list(smoothed)}"
            )
        object.__setattr__(self, "smooth_coefficients", smoothed)
        target = tuple(float(v) for v in self.prior_target)
        if len(target) != len(COEFFICIENTS) or min(target) < 0:
            raise ValueError(
                f"config [solver]: prior_target must be {len(COEFFICIENTS)} numbers >= 0 "
                f"(one per coefficient {COEFFICIENTS}), got {list(self.prior_target)}"
            )
        object.__setattr__(self, "prior_target", target)
        if not 0 < self.first_start <= self.mu_max / self.mu_prior:
            raise ValueError(
                f"config [solver]: first_start must be > 0 and <= mu_max / mu_prior "
                f"({self.mu_max / self.mu_prior:g}, μ's bound), got {self.first_start}"
            )

    @property
    def retry_options(self) -> Options | None:
        """The IPOPT options of a window's second solve: ``retry_ipopt`` over ``ipopt``; None
        where they are ``ipopt``'s own (the same solve again: no retry)."""
        options = self.ipopt.merged(self.retry_ipopt, "solver.retry_ipopt")
        return None if options == self.ipopt else options

    def to_dict(self) -> dict:
        """Plain JSON-ready values (option tables as plain dicts, every option merged)."""
        return section_dict(self)

    @classmethod
    def from_dict(cls, values: Mapping) -> SolverConfig:
        """Build from a mapping (e.g. a TOML table); unknown keys are an error."""
        return dataclass_from_dict(cls, values, "solver")


@dataclass(frozen=True)
class Config:
    """The configuration of a run: filter, contact law and solver."""

    filter: FilterConfig = field(default_factory=FilterConfig)
    contact_law: ContactLawConfig = field(default_factory=ContactLawConfig)
    solver: SolverConfig = field(default_factory=SolverConfig)

    _SECTIONS = {"filter": FilterConfig, "contact_law": ContactLawConfig, "solver": SolverConfig}

    def __post_init__(self) -> None:
        for name, kind in self._SECTIONS.items():
            section = getattr(self, name)
            if not isinstance(section, kind):
                raise ValueError(
                    f"config [{name}]: must be a {kind.__name__}, got {type(section).__name__}"
                )
            for f in dataclasses.fields(section):  # the configuration keys caches: hashable
                value = getattr(section, f.name)
                try:
                    hash(value)
                except TypeError:
                    raise ValueError(
                        f"config [{name}]: {f.name} must be a number, string, boolean or an "
                        f"array of them, got {value!r}"
                    ) from None
        if not self.solver.touch_tolerance_m < self.contact_law.d0_m:
            raise ValueError(
                f"config [solver]: touch_tolerance_m ({self.solver.touch_tolerance_m:g} m) must "
                f"be below [contact_law] d0_m ({self.contact_law.d0_m:g} m): points beyond the "
                "surface by more than the buffer make no force"
            )

    def to_dict(self) -> dict:
        """Plain JSON-ready values of every section (option tables as plain dicts)."""
        return {name: section_dict(getattr(self, name)) for name in self._SECTIONS}

    def digest(self) -> str:
        """A stable hash (sha256 of the sorted JSON) of the whole configuration."""
        text = json.dumps(self.to_dict(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()

    @classmethod
    def from_dict(cls, values: dict) -> Config:
        unknown = sorted(set(values) - set(cls._SECTIONS))
        if unknown:
            raise ValueError(
                f"config: unknown section(s) {unknown}; known: {sorted(cls._SECTIONS)}"
            )
        sections = {
            name: dataclass_from_dict(kind, values.get(name, {}), name)
            for name, kind in cls._SECTIONS.items()
        }
        return cls(**sections)

    @classmethod
    def from_toml(cls, path: str | Path) -> Config:
        """Load a TOML file (sections as in the module docstring)."""
        try:
            import tomllib
        except ModuleNotFoundError:  # Python 3.10
            import tomli as tomllib
        with open(path, "rb") as fh:
            try:
                values = tomllib.load(fh)
            except tomllib.TOMLDecodeError as exc:
                raise ValueError(f"{path}: not valid TOML: {exc}") from exc
        try:
            return cls.from_dict(values)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{path}: {exc}") from exc

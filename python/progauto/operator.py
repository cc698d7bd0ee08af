"""A simulated person teaching the robot by kinesthetic guidance.

The operator is a person holding the end-effector: an impedance (hand stiffness and
damping) between the robot's end-effector and the person's *hand target*, which follows
an intended trajectory that the person repeats cycle after cycle, varying a little each
time. The wrench the person applies on the robot (world frame, at the end-effector point,
``[force; torque]``) is::

    F   = K_h   (p_h - p)                 + D_h   (v_h     - p_dot)
    tau = K_rot rotvec(Q_h * Q^-1)        + D_rot (omega_h - omega)

with ``rotvec`` the full-angle rotation vector (the ``w >= 0`` branch, so ``Q`` and ``-Q``
give the same wrench). The stiffnesses and dampings are isotropic (a simplification: a
real arm's endpoint impedance is an ellipse).

What the person sees
--------------------
Only what a person could: the end-effector pose and twist (``p``, ``Q``, ``v``), the force
on their own hand (which is the wrench they apply, so nothing to pass) and whether the
robot "moves by itself" (``autonomous``, like a light on the robot). Nothing of the
controller's internals (reference, stiffness, tank) enters.

Behaviour
---------
* **Task.** A :class:`Task` is a list of :class:`Segment` (via poses and a nominal
  duration), repeated cycle after cycle (cycle 0 is the first, free demonstration). Each
  (cycle, segment) repetition gets its own variation from a generator seeded with
  ``(seed, cycle, segment)``, so a repetition is reproducible whatever happened before it
  (:meth:`Operator.plan`): interior via points are offset by Gaussian noise
  (``via_noise_m`` / ``via_noise_rad`` per axis), the segment end by smaller noise
  (``end_noise_m`` / ``end_noise_rad``), the duration is scaled by ``exp(timing_std * N)``
  and the dwell at the segment end is uniform in ``[dwell_min_s, dwell_max_s]``. The
  minimum-jerk spline through the offset via points (:mod:`progauto.trajectory`) makes the
  path offset smooth. A segment's intended trajectory starts at the robot's actual pose
  when the segment starts (the hand is on the robot), at rest, and passes through
  ``via[1:]``; ``via[0]`` is only the nominal start.
* **Yielding.** The person yields to what they feel *across* the path but keeps their own
  timing *along* it. A yield offset ``y`` relaxes with time constant ``yield_time_s``
  toward ``yield_gain`` times the robot's deviation from the intended point projected
  perpendicular to the intended velocity, and the hand target is the intended point
  plus the perpendicular part of ``y``. The projector is weighted by the intended speed,
  ``P = (|v|^2 I - v v^T) / (|v|^2 + v_ref^2)`` (``v_ref`` = ``yield_speed_ref_m_per_s``):
  full perpendicular projection while moving, no yield at rest (the person holds the
  goal at the end of a segment). Orientation yields the same way across the intended
  angular velocity (``yield_rate_ref_rad_per_s``). The hand target velocity is the
  intended velocity plus ``P dy/dt``. An operator that also yielded along the path would
  just follow the robot's timing and the DMP's synchronisation would never be exercised
  (DESIGN.md, "Simulated operator"): this fast yield stays across the path only. At a
  via point passed at rest inside a segment (``Segment.stop_at_via``, Fig. 8's task)
  there is no "along": the person yields in every direction there, and while turning in
  place (``rest_yield``), and holds only the segment's end.
* **Pace adaptation** (slow, along the path; ``pace_*`` parameters). The person's
  progress along the intended trajectory runs at a pace ``r``: the trajectory is
  evaluated at the path time ``s`` with ``ds/dt = r`` (``s`` in the path's own time
  coordinates, equal to the wall-clock time when the segment starts), and ``r`` relaxes
  with time constant ``pace_time_s`` toward
  ``clip(1 + f_along / pace_force_N, pace_min, pace_max)``. ``f_along`` is the force the
  robot exerts on the hand (minus the hand impedance's force on the robot) along the unit
  intended velocity, while the intended speed exceeds ``yield_speed_ref_m_per_s``
  (otherwise the target is 1): pulled forward the person speeds up, held back they slow
  down. Only the hand impedance's force counts (not the blend-out of a modification
  push, the person's own force), and only translation (a pure rotation keeps the
  person's timing: its intended translational speed is below v_ref). The hand target
  moves at the pace, ``v_h = r v_i`` (``omega_h = r omega_i``) plus the yield term
  (:attr:`Operator.pace`, :attr:`Operator.path_time`). ``r`` is reset to 1 (and ``s`` to the wall-clock time) at each
  segment start; the intended motion ends when ``s`` reaches the segment's last via time,
  then the dwell runs in wall-clock time (the pace changes when the dwell starts and the
  cue comes, not the dwell's length). No adaptation while releasing, pushing or off
  (``r`` is held). Why: in the closed-loop simulation a person keeping their own timing
  exactly, with 5 % duration variation between repetitions (``timing_std``), left along-
  path errors of 4-8 mm inside the controller's 8 mm synchronisation deadband; as the
  controller's stiffness level kappa rose, the robot held the learned timing more stiffly
  (K = kappa * 2000 N/m), the person's force along the path grew (kappa * 2000 N/m * 4-8
  mm), and the stiffness law (26) held kappa near 0.1: a person who never adapts their
  pace could never hand the lead over, whereas in the paper the person follows the robot's
  pace as kappa rises (with ``timing_std = 0`` the simulation reached autonomy). That was
  with the paper's synchronisation (8); the controller's default synchronisation (a
  time-offset law with the lead projected onto the learned path,
  ``Params.sync_form = "projection"``, which also counts the person's force and torque
  as leads with fixtures) now removes such offsets, and the nominal person hands
  over without adapting their pace (README, Results). The adaptation is slow (1 s against the 0.2 s yield) so that over short time scales the
  person still keeps their own timing and synchronisation is exercised. With
  ``pace_force_N=None`` (the default; see its documentation for why) or ``math.inf``,
  ``r`` stays exactly 1 and the operator is exactly the previous model (bit-identical
  ``step`` outputs).
* **Cues.** When the intended trajectory has reached its last via point and the dwell has
  elapsed, the segment ends: the person gives a cue (``cue=True`` on exactly that step)
  if the robot is not autonomous, and starts the next segment at once.
* **Letting go.** Once ``autonomous`` has been true for ``let_go_after_s`` without a
  break, the person releases the grip (the wrench ramps to zero over ``release_time_s``,
  no cues meanwhile) and stays off. The person also releases at once if, the robot being
  autonomous, it moves away from the end point the person holds in the dwell (faster
  than ``move_speed_m_per_s``, farther than ``pull_away_m``): an autonomous robot
  starting the next segment on its own is not held back (translation only: a segment
  that starts with a pure rotation waits for ``let_go_after_s``). While off, the person
  keeps count of the robot's progress by watching it: a segment has ended when the robot
  has moved and then comes to rest (``rest_*``) within ``arrival_tol_*`` of that
  segment's nominal end pose (the current and the next segment are checked).
* **Modification** (optional, :class:`Modification`): from cycle ``from_cycle`` on, a via
  pose is inserted in segment ``segment``. While the person still guides, they simply
  guide the modified path. If they have let go, then the first time the robot runs that
  segment (``grab_after_s`` after it starts moving) and is autonomous, the person grabs
  and pushes toward the new via point with a force rising smoothly (10-15-6 profile) to
  ``push_force_N`` in ``push_rise_s`` (DESIGN.md: about 10 N within 0.2 s), no torque,
  until the robot stops being autonomous (the light goes off). Then the push is blended
  out over ``push_rise_s`` while the impedance takes over on a new intended trajectory
  from the robot's current pose and velocity through the new via point and the rest of
  the segment (duration: the planned one times the remaining share of the path length);
  the person does not yield while executing the modified segment the first time (they
  insist on the new path: yielding to the fixture would undo the modification; in later
  cycles the robot has re-learned it, and they yield as usual); the person cues at its
  end and guides the following segments until the robot is
  autonomous again, then lets go again. If the robot is still autonomous after
  ``push_timeout_s`` of pushing, the person gives up and lets go. A robot that, later,
  runs the old path again is not pushed a second time.

Use
---
::

    op = Operator(task=Task([Segment(via=[(p0, Q0), (p1, Q1)], duration_s=3.0), ...]),
                  params=OperatorParams(), seed=0, modification=None)
    w, cue = op.step(t, p, Q, v, autonomous=flag)   # every control step

``step`` takes the time (s, non-decreasing), the end-effector position (3,), unit
quaternion ``[w, x, y, z]`` (4,) and twist ``[p_dot; omega]`` (6,, world frame), and
returns the wrench (6,) the person applies on the robot and whether a cue is given on
this step. The first call starts the first segment ``start_delay_s`` later (holding the
robot still until then). Pass ``out=`` (a float64 array of shape (6,)) to have the wrench
written there instead of a new array.

The per-step behaviour runs natively (``progauto._core._OperatorCore``,
crates/progauto-sim/src/operator.rs with hand.rs and path.rs: the Python it replaced,
operation for operation, checked bit for bit against that Python in
tests/test_operator.py); this module documents it, validates the parameters and plans:
each segment's intended trajectory is built here once, when it starts (about 0.3 ms),
and handed to the native step. ``Operator.step`` from Python costs about 10 us a step
(benches/native_loop_ab.py's split of 2026-12-22, on the 2-core VM of BENCHMARKS.md),
mostly the call and its argument conversion; ``progauto.sim``'s native loop calls the
native step directly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._core import _OperatorCore
from .trajectory import (
    ROT_LENGTH_SCALE_M,
    MinJerkPath,
    min_jerk_fractions,
    min_jerk_via_times,
    quat_angle,
    quat_mul,
    rotvec_to_quat,
)

#: Longest planned duration of a segment, s (``Segment.duration_s`` is in (0, this]).
SEGMENT_DURATION_MAX_S = 600.0

__all__ = [
    "OperatorParamError",
    "OperatorParams",
    "Segment",
    "Task",
    "Modification",
    "SegmentPlan",
    "Operator",
    "GUIDING",
    "RELEASING",
    "OFF",
    "PUSHING",
]

FloatArray = NDArray[np.floating[Any]]
Pose = Tuple[ArrayLike, ArrayLike]

#: Operator modes (``Operator.mode``).
GUIDING = "guiding"
RELEASING = "releasing"
OFF = "off"
PUSHING = "pushing"


class OperatorParamError(ValueError):
    """An operator parameter (or task, segment, modification field) is out of range."""


_INF = math.inf


@dataclass
class OperatorParams:
    """Parameters of the simulated operator. Units are in the names.

    The hand impedance values are picked inside published ranges of human arm and hand
    impedance before any result was measured (DESIGN.md); scenarios sweep stiffness and
    yield time around them.
    """

    hand_stiffness_N_per_m: float = 200.0
    """K_h, translational hand stiffness (N/m), isotropic; range (0, 5000].
    Endpoint stiffness of a relaxed human arm is a few hundred N/m: postural stiffness
    ellipses with axes of roughly 100-700 N/m (Mussa-Ivaldi, Hogan & Bizzi 1985, J.
    Neurosci. 5(10):2732-2743), a few hundred N/m during reaching, rising with
    co-contraction (Burdet et al. 2001, Nature 414:446-449; Perreault, Kirsch & Crago 2004,
    Exp. Brain Res. 157:507-517). Nominal 200 N/m: relaxed, guiding a compliant robot.
    DESIGN.md's prototype: 150-300 N/m reached autonomy, 400 N/m (with 0.3 s yield) did not."""

    hand_damping_Ns_per_m: float = 25.0
    """D_h, translational hand damping (N s/m), isotropic; range [0, 500].
    Reported human hand/arm endpoint viscosity is of the order of 5-50 N s/m (Tsuji et al.
    1995, Biol. Cybern. 72:475-485; Perreault et al. 2004). Nominal 25 N s/m, a damping
    ratio of about 0.6-0.7 with 200 N/m and a 1-1.5 kg effective hand mass."""

    hand_rot_stiffness_Nm_per_rad: float = 3.0
    """K_rot, rotational stiffness of the grip (N m/rad), isotropic; range [0, 200].
    Passive wrist stiffness is about 1-2.5 N m/rad (Formica et al. 2012, J. Neurophysiol.
    108:1158-1166), several times more with co-contraction. Nominal 3 N m/rad."""

    hand_rot_damping_Nms_per_rad: float = 0.2
    """D_rot, rotational damping of the grip (N m s/rad), isotropic; range [0, 20].
    Wrist viscosity is of the order of 0.02-0.3 N m s/rad, rising with activation (Gielen &
    Houk 1984, J. Neurophysiol. 52(3):553-569). Nominal 0.2 N m s/rad."""

    yield_time_s: float = 0.2
    """Time constant (s) with which the person yields to a deviation across the path;
    range [0.001, 100]. Voluntary responses to a perturbation of the hand start about
    0.1 s after it (long-latency and voluntary responses, e.g. Pruszynski & Scott 2012,
    Exp. Brain Res. 218:341-359); DESIGN.md's prototype reached autonomy with 0.1-0.3 s.
    Nominal 0.2 s."""

    yield_gain: float = 1.0
    """Share (-) of the perpendicular deviation the person eventually accepts; range
    [0, 1]. 1: after a few yield times the person no longer pushes back across the path;
    0: no yielding (pure impedance to the intended path). Nominal 1 (assumed; swept)."""

    yield_speed_ref_m_per_s: float = 0.02
    """v_ref (m/s) of the speed weighting of the translational yield projector; range
    (0, 1]. Below about this intended speed the person does not yield (holds the goal).
    Nominal 0.02 m/s, a few percent of a pick-and-place peak speed (0.2-0.5 m/s)."""

    yield_rate_ref_rad_per_s: float = 0.1
    """omega_ref (rad/s) of the rate weighting of the rotational yield projector; range
    (0, 10]. Nominal 0.1 rad/s (about 6 deg/s)."""

    rest_yield: float = 1.0
    """Share (-) of full yielding while the person passes an interior via point at rest
    (segments with ``stop_at_via``, Fig. 8's task); range [0, 1]. Such a rest is not a
    goal: the person lets the robot settle where it rests (and where it turns in place)
    and keeps holding only the segment's end. The projectors of the yield become
    ``(|v|^2 I - v v^T) / (|v|^2 + v_ref^2) + h c v_ref^2 / (|v|^2 + v_ref^2) I`` (and the
    same with omega), so at rest they are ``h c I``; ``c`` is this value and ``h`` is 1 up
    to the last interior via point, falling smoothly to 0 over the last interval (the
    goal is held). 0 gives the earlier model, in which the person held their noisy rest
    points (1 cm per axis) against the fixture with the full hand stiffness, and on
    Fig. 8's task no variant hands over (seeds 0-3, `python
    benches/param_study.py sync-comparison '{}' --seeds 4 --operator '{"rest_yield":
    0}'`; README). No effect on segments without rests at via points (pick-and-place).
    Nominal 1 (assumed)."""

    via_noise_m: float = 0.01
    """Std (m, per axis) of the per-repetition offset of interior via points; range
    [0, 0.2]. Nominal 1 cm: mid-path spread of repeated free reaching movements, of the
    order of a centimetre (assumed; within the paper's fixture radius r_bar = 2 cm)."""

    via_noise_rad: float = 0.03
    """Std (rad, per axis) of the per-repetition rotation of interior via orientations;
    range [0, 0.5]. Nominal 0.03 rad (1.7 deg; assumed, within theta_bar = 10 deg)."""

    end_noise_m: float = 0.002
    """Std (m, per axis) of the per-repetition offset of a segment's end point (grasp and
    place spots are aimed at); range [0, 0.05]. Nominal 2 mm (endpoint scatter of aimed
    movements is a few mm, e.g. van Beers, Haggard & Wolpert 2004, J. Neurophysiol.
    91:1050-1063)."""

    end_noise_rad: float = 0.01
    """Std (rad, per axis) of the per-repetition rotation of a segment's end orientation;
    range [0, 0.2]. Nominal 0.01 rad (0.6 deg; assumed)."""

    timing_std: float = 0.05
    """Std (-) of the log of the factor scaling each segment's duration; range [0, 0.5].
    Nominal 0.05 (about 5 % movement-time variability between repetitions; assumed)."""

    dwell_min_s: float = 0.3
    """Shortest wait (s) at a segment end before the cue; range [0, 10]. Nominal 0.3 s."""

    dwell_max_s: float = 0.6
    """Longest wait (s) at a segment end before the cue; range [dwell_min_s, 10]. Nominal
    0.6 s (the pause to grasp or release and tap the hand)."""

    start_delay_s: float = 0.5
    """Time (s) from the first ``step`` to the start of the first segment (the person holds
    the robot still meanwhile); range [0, 60]. Nominal 0.5 s."""

    let_go_after_s: float = 0.5
    """How long (s) the robot must have been autonomous, without a break, before the
    person lets go; range [0, 10]. Nominal 0.5 s (noticing the light and deciding)."""

    release_time_s: float = 0.1
    """Duration (s) of the linear release ramp of the wrench when letting go; range
    [0, 2]. Nominal 0.1 s (opening the hand)."""

    rest_speed_m_per_s: float = 0.005
    """Below this end-effector speed (m/s) the person sees the robot at rest (while off);
    range (0, 1]. Nominal 5 mm/s."""

    rest_rate_rad_per_s: float = 0.05
    """Below this angular rate (rad/s) the robot looks at rest; range (0, 10]. Nominal
    0.05 rad/s (3 deg/s)."""

    move_speed_m_per_s: float = 0.03
    """Above this speed (m/s) the robot looks moving; range (rest_speed_m_per_s, 10].
    Nominal 3 cm/s."""

    move_rate_rad_per_s: float = 0.2
    """Above this angular rate (rad/s) the robot looks moving; range
    (rest_rate_rad_per_s, 100]. Nominal 0.2 rad/s."""

    pull_away_m: float = 0.01
    """In the dwell, an autonomous robot moving away from the held end point farther than
    this (m) makes the person let go at once; range (0, 1]. Nominal 1 cm (2 N felt with
    200 N/m hand stiffness)."""

    arrival_tol_m: float = 0.03
    """Distance (m) to a segment's nominal end within which a robot at rest has finished
    that segment (as a person judges it); range (0, 1]. Nominal 3 cm."""

    arrival_tol_rad: float = 0.2
    """Angle (rad) to a segment's nominal end orientation within which a robot at rest has
    finished that segment; range (0, pi]. Nominal 0.2 rad (11 deg)."""

    push_force_N: float = 10.0
    """Force (N) of the modification push once risen; range (0, 200]. Nominal 10 N
    (DESIGN.md, "Scenarios and metrics": about 10 N within 0.2 s)."""

    push_rise_s: float = 0.2
    """Rise time (s) of the push force (10-15-6 profile), also the blend time from the
    push to the impedance; range (0, 5]. Nominal 0.2 s (DESIGN.md)."""

    push_timeout_s: float = 2.0
    """Pushing longer than this (s) without the robot leaving autonomy, the person gives up
    and lets go; range [push_rise_s, 60]. Nominal 2 s."""

    pace_force_N: Optional[float] = None
    """Along-path force (N) felt on the hand that changes the person's pace by 100 %
    (pace target ``1 + f_along / pace_force_N``); range (0, inf], or None. None (the
    default) or ``math.inf``: no pace adaptation, exactly the model without it.
    Proposed value 10 N: 1 N felt along the path changes the pace by 10 %; a robot
    holding the learned timing with kappa near 0.1 (200 N/m) against the person's 4-8 mm
    timing error pushes 1-2 N along the path (the measurement in the module docstring),
    a 10-20 % pace change, more than the 5 % timing variation (assumed, not measured on
    people). Not the default: the felt force also contains the drag of moving the robot
    (its inertia and damping: about 1.7-2 N along the path on average in the first, free
    demonstration, where kappa = 0), which this law reads as being held back. In the
    closed-loop pick-and-place with fixtures (seeds 0 and 1), 10 N slowed every
    demonstration to a pace of 0.75-0.8 and autonomy was not reached in 70 s even with
    ``timing_std = 0``, which reached it without adaptation (5-6 demonstrations, with the
    defaults of that time and the 4.5 s pace); 30 N
    kept that case (6-7 demonstrations) and with ``timing_std = 0.05`` reached autonomy
    for seed 0 (6 demonstrations; none without adaptation) but not for seed 1."""

    pace_time_s: float = 1.0
    """Time constant (s) with which the pace relaxes toward its target; range
    [0.001, 100]. Nominal 1 s: much slower than the 0.2 s yield across the path, so that
    at short time scales the person keeps their own timing (synchronisation is exercised)
    and only over a segment or more follows the robot's pace (assumed; swept)."""

    pace_min: float = 0.5
    """Slowest pace (-), as a share of the person's own timing; range (0, 1]. Nominal
    0.5: held back, a person at most halves their speed rather than stopping."""

    pace_max: float = 1.5
    """Fastest pace (-); range [1, 10]. Nominal 1.5: pulled forward, a person at most
    goes 50 % faster than their own timing."""

    least_jerk_via_times: bool = False
    """Via times of the person's spline movements: False (nominal) spreads them by path
    length (:func:`~progauto.trajectory.min_jerk_fractions`); True chooses the times of
    least jerk (:func:`~progauto.trajectory.min_jerk_via_times`, Flash and Hogan's
    via-point model, in which the via time is part of the optimum) for every plan without
    given ``Segment.via_fractions``, for the modified segment and for the rest of it after
    the push. No effect with ``stop_at_via``. Where a via point lies off the line (the
    modification's, 8 cm beside the path), the length rule makes the spline swing to the
    other side of the line, 6 cm before the via point and 4.5 cm after it, and the robot
    following that swing carried the object into the container's wall (README, Known
    limits); the least-jerk times halve the swing. Off by default: measured with it on,
    the main tables get worse (with fixtures seed 0 needs 7 demonstrations instead of 3,
    and the practised person's seed 9 needs 5; without fixtures autonomy on 7 and 1 of
    10 seeds instead of 10 and 9), while after a modification autonomy returns sooner
    (README)."""

    _RANGES = {
        # name: (low, low_inclusive, high, high_inclusive); a high of inf (inclusive)
        # accepts inf; None is accepted for the names in _OPTIONAL.
        "hand_stiffness_N_per_m": (0.0, False, 5000.0, True),
        "hand_damping_Ns_per_m": (0.0, True, 500.0, True),
        "hand_rot_stiffness_Nm_per_rad": (0.0, True, 200.0, True),
        "hand_rot_damping_Nms_per_rad": (0.0, True, 20.0, True),
        "yield_time_s": (0.001, True, 100.0, True),
        "yield_gain": (0.0, True, 1.0, True),
        "yield_speed_ref_m_per_s": (0.0, False, 1.0, True),
        "yield_rate_ref_rad_per_s": (0.0, False, 10.0, True),
        "rest_yield": (0.0, True, 1.0, True),
        "via_noise_m": (0.0, True, 0.2, True),
        "via_noise_rad": (0.0, True, 0.5, True),
        "end_noise_m": (0.0, True, 0.05, True),
        "end_noise_rad": (0.0, True, 0.2, True),
        "timing_std": (0.0, True, 0.5, True),
        "dwell_min_s": (0.0, True, 10.0, True),
        "dwell_max_s": ("dwell_min_s", True, 10.0, True),
        "start_delay_s": (0.0, True, 60.0, True),
        "let_go_after_s": (0.0, True, 10.0, True),
        "release_time_s": (0.0, True, 2.0, True),
        "rest_speed_m_per_s": (0.0, False, 1.0, True),
        "rest_rate_rad_per_s": (0.0, False, 10.0, True),
        "move_speed_m_per_s": ("rest_speed_m_per_s", False, 10.0, True),
        "move_rate_rad_per_s": ("rest_rate_rad_per_s", False, 100.0, True),
        "pull_away_m": (0.0, False, 1.0, True),
        "arrival_tol_m": (0.0, False, 1.0, True),
        "arrival_tol_rad": (0.0, False, math.pi, True),
        "push_force_N": (0.0, False, 200.0, True),
        "push_rise_s": (0.0, False, 5.0, True),
        "push_timeout_s": ("push_rise_s", True, 60.0, True),
        "pace_force_N": (0.0, False, _INF, True),
        "pace_time_s": (0.001, True, 100.0, True),
        "pace_min": (0.0, False, 1.0, True),
        "pace_max": (1.0, True, 10.0, True),
    }
    _OPTIONAL = frozenset({"pace_force_N"})

    _FLAGS = frozenset({"least_jerk_via_times"})

    def __post_init__(self) -> None:
        for f in fields(self):
            name = f.name
            value = getattr(self, name)
            if name in self._FLAGS:
                if not isinstance(value, (bool, np.bool_)):
                    raise OperatorParamError(f"OperatorParams.{name} = {value!r}: must be True or False")
                setattr(self, name, bool(value))
                continue
            if value is None and name in self._OPTIONAL:
                continue
            lo: Any
            lo, lo_inc, hi, hi_inc = self._RANGES[name]
            lo_name = None
            if isinstance(lo, str):
                lo_name, lo = lo, getattr(self, lo)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            if ok:
                x = float(value)
                ok = (
                    (math.isfinite(x) or (x == hi and hi_inc))
                    and (x >= lo if lo_inc else x > lo)
                    and (x <= hi if hi_inc else x < hi)
                )
            if not ok:
                lo_txt = f"{lo_name} = {lo!r}" if lo_name else repr(lo)
                raise OperatorParamError(
                    f"OperatorParams.{name} = {value!r} is out of range: allowed "
                    f"{'[' if lo_inc else '('}{lo_txt}, {hi!r}{']' if hi_inc else ')'}"
                    + (" or None" if name in self._OPTIONAL else "")
                )
            setattr(self, name, float(value))


# ------------------------------------------------------------------------ the task


def _pose_arrays(pose: Any, what: str) -> Tuple[FloatArray, FloatArray]:
    try:
        p, q = pose
    except (TypeError, ValueError):
        raise OperatorParamError(f"{what}: expected a pose (p, Q), got {pose!r}") from None
    p = np.array(p, dtype=float).reshape(-1)
    q = np.array(q, dtype=float).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise OperatorParamError(f"{what}: position must be 3 finite numbers, got {p.tolist()}")
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        raise OperatorParamError(f"{what}: quaternion must be 4 finite numbers [w, x, y, z], got {q.tolist()}")
    n = float(np.linalg.norm(q))
    if abs(n - 1.0) > 1e-6:
        raise OperatorParamError(f"{what}: quaternion must have unit norm (within 1e-6), got norm {n!r}")
    return p, q / n


@dataclass
class Segment:
    """One motion segment of the task, between two cues.

    via: poses ``(p (3,), Q (4,) [w, x, y, z])``, at least 2; ``via[0]`` is the nominal
        start (the realised trajectory starts at the robot's pose), ``via[-1]`` the end.
    duration_s: nominal duration (s) from the start to the last via point, in (0, 600].
    stop_at_via: pass the via points at rest (one minimum-jerk movement between each
        pair, e.g. translate, then rotate in place) instead of the smooth spline.
    via_fractions: via times as fractions of the duration (0, increasing, 1); default
        from the path length (:func:`progauto.trajectory.min_jerk_fractions`).
    """

    via: Sequence[Pose]
    duration_s: float
    stop_at_via: bool = False
    via_fractions: Optional[Sequence[float]] = None
    positions: FloatArray = field(init=False, repr=False)
    quaternions: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        via = list(self.via)
        if len(via) < 2:
            raise OperatorParamError(f"Segment.via: need at least 2 via poses, got {len(via)}")
        arrs = [_pose_arrays(v, f"Segment.via[{k}]") for k in range(len(via)) for v in [via[k]]]
        self.positions = np.array([a[0] for a in arrs])
        self.quaternions = np.array([a[1] for a in arrs])
        d = self.duration_s
        if not isinstance(d, (int, float)) or isinstance(d, bool) or not (0.0 < float(d) <= SEGMENT_DURATION_MAX_S):
            raise OperatorParamError(
                f"Segment.duration_s = {d!r} is out of range: allowed (0, {SEGMENT_DURATION_MAX_S:g}]"
            )
        self.duration_s = float(d)
        if self.via_fractions is not None:
            fr = np.array(self.via_fractions, dtype=float).reshape(-1)
            if (
                fr.shape != (len(via),)
                or not np.all(np.isfinite(fr))
                or fr[0] != 0.0
                or fr[-1] != 1.0
                or np.any(np.diff(fr) <= 0.0)
            ):
                raise OperatorParamError(
                    f"Segment.via_fractions = {list(self.via_fractions)!r}: need {len(via)} "
                    "strictly increasing values from 0 to 1"
                )
            self.via_fractions = tuple(fr.tolist())
        # Build once to check the orientations fit the spline's chart.
        try:
            MinJerkPath(
                self.fractions(self.positions, self.quaternions) * self.duration_s,
                self.positions,
                self.quaternions,
                stop_at_via=self.stop_at_via,
            )
        except ValueError as e:
            raise OperatorParamError(f"Segment.via: {e}") from None

    def fractions(self, positions: FloatArray, quaternions: FloatArray) -> FloatArray:
        """Via time fractions for these (possibly offset) via poses."""
        if self.via_fractions is not None:
            return np.array(self.via_fractions, dtype=float)
        return min_jerk_fractions(positions, quaternions, stop_at_via=self.stop_at_via)


@dataclass
class Task:
    """The repeated task: segments in order; the end of each is the start of the next and
    the last one ends where the first starts (within 1e-4 m and 1e-3 rad)."""

    segments: Sequence[Segment]

    def __post_init__(self) -> None:
        segs = list(self.segments)
        if not segs:
            raise OperatorParamError("Task.segments: need at least one segment")
        for k, s in enumerate(segs):
            if not isinstance(s, Segment):
                raise OperatorParamError(f"Task.segments[{k}]: expected a Segment, got {type(s).__name__}")
        n = len(segs)
        for k in range(n):
            a, b = segs[k], segs[(k + 1) % n]
            dp = float(np.linalg.norm(a.positions[-1] - b.positions[0]))
            da = float(quat_angle(a.quaternions[-1], b.quaternions[0]))
            if dp > 1e-4 or da > 1e-3:
                raise OperatorParamError(
                    f"Task.segments: segment {k} ends {dp:.4g} m / {da:.4g} rad away from the start "
                    f"of segment {(k + 1) % n} (the task is repeated: segments must join, "
                    "and the last must end at the first one's start)"
                )
        self.segments = tuple(segs)


@dataclass
class Modification:
    """A change the person imposes from cycle ``from_cycle`` on: ``via_point`` (a pose
    ``(p, Q)``) inserted in segment ``segment`` before its via ``insert_at`` (1 ...
    len(via) - 1; default the middle, ``len(via) // 2``). ``grab_after_s``: if the robot
    is autonomous, the person grabs this long (s, in [0, 60]) after the robot starts moving
    in that segment. Checked against the task by :class:`Operator` (raising
    :class:`OperatorParamError` naming the field)."""

    segment: int
    from_cycle: int
    via_point: Pose
    insert_at: Optional[int] = None
    grab_after_s: float = 0.5


@dataclass(frozen=True)
class SegmentPlan:
    """One repetition of a segment, as the person intends it (:meth:`Operator.plan`).

    positions (m, 3) / quaternions (m, 4): via poses with this repetition's offsets
    (``[0]`` is the nominal start, replaced by the robot's pose when executed);
    fractions (m,): via times / duration; duration_s: this repetition's duration (s);
    dwell_s: wait at the end before the cue (s); modified: the modification's via point is
    included (at index ``insert_at``).
    """

    cycle: int
    segment: int
    positions: FloatArray
    quaternions: FloatArray
    fractions: FloatArray
    duration_s: float
    dwell_s: float
    stop_at_via: bool
    modified: bool
    insert_at: Optional[int]


def _path_length(pos: FloatArray, quat: FloatArray) -> float:
    return float(
        np.sum(np.linalg.norm(np.diff(pos, axis=0), axis=1))
        + ROT_LENGTH_SCALE_M * np.sum(quat_angle(quat[1:], quat[:-1]))
    )


class Operator:
    """The simulated person (see the module docstring for the behaviour).

    Parameters
    ----------
    task : the repeated :class:`Task`.
    params : :class:`OperatorParams` (defaults: the nominal person).
    seed : non-negative int; every repetition's variation is drawn from
        ``numpy.random.default_rng((seed, cycle, segment))``.
    modification : optional :class:`Modification`.

    Attributes (read-only)
    ----------------------
    cycle, segment : the task cycle (0 = the first, free demonstration) and segment the
        person is executing; while off, the segment whose end they wait to see.
    holding : the person's hand is on the robot (mode guiding, releasing or pushing).
    mode : ``"guiding"``, ``"releasing"``, ``"off"`` or ``"pushing"``.
    path : the current intended :class:`~progauto.trajectory.MinJerkPath` (None before
        the first step).
    push_start_time : time (s) the modification push started, or None.
    pace, path_time : the pace ``r`` and the path time ``s`` of the last step (pace
        adaptation, see the module docstring).
    events : list of ``(t, kind, cycle, segment)`` with kind in ``"start"``,
        ``"cue"``, ``"segment_end"`` (a segment ended without a cue, the robot being
        autonomous), ``"release"``, ``"let_go"``, ``"robot_segment_end"`` (seen while
        off), ``"grab"``, ``"push_end"``, ``"give_up"``.
    """

    def __init__(
        self,
        task: Task,
        params: Optional[OperatorParams] = None,
        seed: int = 0,
        modification: Optional[Modification] = None,
    ) -> None:
        if not isinstance(task, Task):
            raise TypeError(f"task: expected a Task, got {type(task).__name__}")
        self.task = task
        self.params = OperatorParams() if params is None else params
        if not isinstance(self.params, OperatorParams):
            raise TypeError(f"params: expected OperatorParams, got {type(self.params).__name__}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise OperatorParamError(f"seed = {seed!r}: expected a non-negative int")
        self.seed = int(seed)
        self.modification = modification
        self._mod_pose: Optional[Tuple[FloatArray, FloatArray]] = None
        self._mod_insert = 0
        if modification is not None:
            self._check_modification(modification)

        P = self.params
        pf = P.pace_force_N
        pace_on = pf is not None and pf != _INF
        hand = (
            P.hand_stiffness_N_per_m, P.hand_damping_Ns_per_m, P.hand_rot_stiffness_Nm_per_rad,
            P.hand_rot_damping_Nms_per_rad, P.yield_time_s, P.yield_speed_ref_m_per_s**2,
            P.yield_rate_ref_rad_per_s**2, P.rest_yield, 1.0 / pf if pf is not None and pace_on else 0.0,
            P.pace_min, P.pace_max,
        )  # fmt: skip
        behaviour = (
            P.yield_gain, P.pace_time_s, 1.0 if pace_on else 0.0, P.start_delay_s,
            P.let_go_after_s, P.release_time_s, P.rest_speed_m_per_s**2,
            P.rest_rate_rad_per_s**2, P.move_speed_m_per_s**2, P.move_rate_rad_per_s**2,
            P.pull_away_m**2, P.arrival_tol_m**2, math.cos(0.5 * P.arrival_tol_rad),
            P.push_force_N, P.push_rise_s, P.push_timeout_s,
        )  # fmt: skip
        mod = modification
        # The per-step behaviour runs natively (progauto_sim::operator, the Python it
        # replaced operation for operation); it calls back _segment_path,
        # _modified_rest_path and _grab_target when the person plans.
        self._core = _OperatorCore(
            [float(x) for x in hand],
            [float(x) for x in behaviour],
            [s.positions[-1].tolist() for s in task.segments],
            [s.quaternions[-1].tolist() for s in task.segments],
            None if mod is None else (int(mod.segment), int(mod.from_cycle), float(mod.grab_after_s)),
        )
        self._core_step = self._core.step
        self._n_seg = len(task.segments)
        self.path: Optional[MinJerkPath] = None
        self._events: List[Tuple[float, str, int, int]] = []
        self._plan_cache: Dict[Tuple[int, int], SegmentPlan] = {}

    # ----------------------------------------------------------------- properties

    @property
    def cycle(self) -> int:
        return int(self._core.cycle)

    @property
    def segment(self) -> int:
        return int(self._core.segment)

    @property
    def mode(self) -> str:
        return str(self._core.mode)

    @property
    def holding(self) -> bool:
        return self._core.mode != OFF

    @property
    def pace(self) -> float:
        """The person's current pace ``r`` (-): the rate of their progress along the intended
        trajectory relative to their own timing (1 without pace adaptation); the next step
        advances the path time at this rate."""
        return float(self._core.pace)

    @property
    def path_time(self) -> float:
        """The path time ``s`` (s, in the current path's time coordinates, as ``path.t0`` and
        ``path.t1``) at which the intended trajectory was evaluated on the last step that
        applied the impedance; equal to that step's ``t`` without pace adaptation. -inf
        before it."""
        return float(self._core.path_time)

    @property
    def push_start_time(self) -> Optional[float]:
        """Time (s) the modification push started, or None."""
        return self._core.push_start_time  # type: ignore[no-any-return]

    @property
    def events(self) -> List[Tuple[float, str, int, int]]:
        """``(t, kind, cycle, segment)`` of every event so far (see the class docs); a new
        list on every read."""
        self._events.extend(self._core.events_since(len(self._events)))
        return list(self._events)

    def intended_pose(self, t: float) -> Optional[Tuple[FloatArray, FloatArray]]:
        """The intended pose (p, Q) of the current intended trajectory at wall-clock time
        ``t``, i.e. at path time ``t`` plus the current offset of the path time (0 without
        pace adaptation; held at the path's ends outside its time span), without the yield
        offset; None before the first step."""
        if self.path is None:
            return None
        return self.path.pose(float(t) + self._core.lag)

    @property
    def hand_target(self) -> Optional[Tuple[FloatArray, FloatArray]]:
        """The hand target (p_h, Q_h) of the last step that applied the impedance, or None."""
        last = self._core.last
        if last is None:
            return None
        S, (ox, oy, oz), Y = last
        p_h = np.array([S[0] + ox, S[1] + oy, S[2] + oz])
        Q_h = quat_mul(rotvec_to_quat(list(Y)), np.array(S[3:7]))
        return p_h, Q_h

    # ------------------------------------------------------------------- planning

    def _check_modification(self, m: Modification) -> None:
        n = len(self.task.segments)
        if isinstance(m.segment, bool) or not isinstance(m.segment, (int, np.integer)) or not 0 <= m.segment < n:
            raise OperatorParamError(f"Modification.segment = {m.segment!r} is out of range: allowed 0 ... {n - 1}")
        if isinstance(m.from_cycle, bool) or not isinstance(m.from_cycle, (int, np.integer)) or m.from_cycle < 0:
            raise OperatorParamError(f"Modification.from_cycle = {m.from_cycle!r}: expected an int >= 0")
        nv = len(self.task.segments[m.segment].positions)
        ins = nv // 2 if m.insert_at is None else m.insert_at
        if isinstance(ins, bool) or not isinstance(ins, (int, np.integer)) or not 1 <= ins <= nv - 1:
            raise OperatorParamError(f"Modification.insert_at = {m.insert_at!r} is out of range: allowed 1 ... {nv - 1}")
        g = m.grab_after_s
        if isinstance(g, bool) or not isinstance(g, (int, float)) or not (0.0 <= float(g) <= 60.0):
            raise OperatorParamError(f"Modification.grab_after_s = {g!r} is out of range: allowed [0, 60]")
        self._mod_pose = _pose_arrays(m.via_point, "Modification.via_point")
        self._mod_insert = int(ins)
        seg = self.task.segments[m.segment]
        pos = np.insert(seg.positions, self._mod_insert, self._mod_pose[0], axis=0)
        quat = np.insert(seg.quaternions, self._mod_insert, self._mod_pose[1], axis=0)
        try:
            MinJerkPath(seg.fractions(pos, quat) * seg.duration_s, pos, quat, stop_at_via=seg.stop_at_via)
        except ValueError as e:
            raise OperatorParamError(f"Modification.via_point: {e}") from None

    def plan(self, cycle: int, segment: int) -> SegmentPlan:
        """The person's intention for ``segment`` in ``cycle`` (deterministic in the seed)."""
        key = (int(cycle), int(segment))
        cached = self._plan_cache.get(key)
        if cached is not None:
            return cached
        if not 0 <= key[1] < self._n_seg or key[0] < 0:
            raise ValueError(f"plan: no segment {segment} in cycle {cycle}")
        P = self.params
        seg = self.task.segments[key[1]]
        rng = np.random.default_rng((self.seed, key[0], key[1]))
        factor = math.exp(P.timing_std * float(rng.standard_normal()))
        dwell = float(rng.uniform(P.dwell_min_s, P.dwell_max_s))
        m = len(seg.positions)
        sd_p = np.full((m, 1), P.via_noise_m)
        sd_r = np.full((m, 1), P.via_noise_rad)
        sd_p[-1], sd_r[-1] = P.end_noise_m, P.end_noise_rad
        dp = rng.standard_normal((m, 3)) * sd_p
        dr = rng.standard_normal((m, 3)) * sd_r
        dp[0] = 0.0
        dr[0] = 0.0
        pos = seg.positions + dp
        quat = quat_mul(rotvec_to_quat(dr), seg.quaternions)
        mod = self.modification
        modified = mod is not None and key[1] == mod.segment and key[0] >= mod.from_cycle
        insert_at: Optional[int] = None
        if modified:
            assert self._mod_pose is not None
            mp = self._mod_pose[0] + rng.standard_normal(3) * P.via_noise_m
            mq = quat_mul(rotvec_to_quat(rng.standard_normal(3) * P.via_noise_rad), self._mod_pose[1])
            insert_at = self._mod_insert
            pos = np.insert(pos, insert_at, mp, axis=0)
            quat = np.insert(quat, insert_at, mq, axis=0)
        if P.least_jerk_via_times and not seg.stop_at_via and (seg.via_fractions is None or modified):
            fr = min_jerk_via_times(pos, quat)
        elif seg.via_fractions is not None and modified:
            # Keep the given fractions for the original vias; place the new one by length.
            fr = min_jerk_fractions(pos, quat, stop_at_via=seg.stop_at_via)
        else:
            fr = seg.fractions(pos, quat)
        plan = SegmentPlan(
            cycle=key[0],
            segment=key[1],
            positions=pos,
            quaternions=quat,
            fractions=fr,
            duration_s=seg.duration_s * factor,
            dwell_s=dwell,
            stop_at_via=seg.stop_at_via,
            modified=modified,
            insert_at=insert_at,
        )
        if len(self._plan_cache) > 64:
            self._plan_cache.clear()
        self._plan_cache[key] = plan
        return plan

    def _segment_path(
        self, cycle: int, segment: int, t_start: float, p: Sequence[float], q: Sequence[float]
    ) -> Tuple[MinJerkPath, float, bool]:
        """The intended trajectory of (cycle, segment) from the robot's pose at t_start
        (called by the native step when a segment starts): ``(path, dwell_s, modified)``."""
        plan = self.plan(cycle, segment)
        pos = plan.positions.copy()
        quat = plan.quaternions.copy()
        pos[0] = p
        quat[0] = q
        self.path = MinJerkPath(t_start + plan.fractions * plan.duration_s, pos, quat, stop_at_via=plan.stop_at_via)
        return self.path, plan.dwell_s, plan.modified

    def _modified_rest_path(
        self, cycle: int, segment: int, t: float, p: Sequence[float], q: Sequence[float], v: Sequence[float]
    ) -> Tuple[MinJerkPath, float]:
        """After the push: from the robot's pose and velocity through the new via point
        and the rest of the modified segment (called by the native step): ``(path, dwell_s)``."""
        plan = self.plan(cycle, segment)
        ins = plan.insert_at
        assert ins is not None
        pos = np.vstack([np.asarray(p, dtype=float)[None, :], plan.positions[ins:]])
        quat = np.vstack([np.asarray(q, dtype=float)[None, :], plan.quaternions[ins:]])
        share = _path_length(pos, quat) / max(_path_length(plan.positions, plan.quaternions), 1e-9)
        duration = max(plan.duration_s * min(share, 1.0), 0.3)
        if self.params.least_jerk_via_times and not plan.stop_at_via:
            fr = min_jerk_via_times(pos, quat, duration_s=duration, v0=v[:3], omega0=v[3:])
        else:
            fr = min_jerk_fractions(pos, quat, stop_at_via=plan.stop_at_via)
        self.path = MinJerkPath(
            t + fr * duration, pos, quat, stop_at_via=plan.stop_at_via, v0=v[:3], omega0=v[3:]
        )
        return self.path, plan.dwell_s

    def _grab_target(self, cycle: int, segment: int, p: Sequence[float]) -> Tuple[float, Tuple[float, float, float]]:
        """The grab (called by the native step): the distance to the new via point and
        the unit direction towards it (meaningful when the distance exceeds 1 mm)."""
        plan = self.plan(cycle, segment)
        assert plan.insert_at is not None
        target = plan.positions[plan.insert_at]
        px, py, pz = p
        d = np.array([target[0] - px, target[1] - py, target[2] - pz])
        nd = float(np.linalg.norm(d))
        if nd == 0.0:
            return nd, (0.0, 0.0, 0.0)
        return nd, ((target[0] - px) / nd, (target[1] - py) / nd, (target[2] - pz) / nd)

    def _start_modified_rest(self, t: float, p: Sequence[float], q: Sequence[float], v: Sequence[float]) -> None:
        """The person starts the modified rest of the current segment now (tests)."""
        self._core.start_modified_rest(self, float(t), list(p), list(q), list(v))

    def _set_cycle_segment(self, cycle: int, segment: int) -> None:
        """Puts the person at (cycle, segment) (tests start the person mid-task)."""
        self._core.set_cycle_segment(int(cycle), int(segment))

    # ------------------------------------------------------------------------ step

    def step(
        self,
        t: float,
        p: ArrayLike,
        Q: ArrayLike,
        v: ArrayLike,
        autonomous: bool = False,
        out: Optional[FloatArray] = None,
    ) -> Tuple[FloatArray, bool]:
        """Advance the person to time ``t`` and return ``(wrench, cue)``.

        t: time (s), non-decreasing between calls. p: end-effector position (3,), m.
        Q: end-effector unit quaternion [w, x, y, z] (4,). v: twist [p_dot; omega] (6,),
        m/s and rad/s, world frame. autonomous: the robot shows it moves by itself.
        out: optional float64 array (6,) to write the wrench into (returned).
        Returns the wrench [F; tau] (N, N m; world frame, at the end-effector point) the
        person applies on the robot, and whether a cue is given on this step.

        The behaviour (module docstring) runs natively, in progauto._core._OperatorCore
        (crates/progauto-sim/src/operator.rs, with the hand of hand.rs and the trajectory
        of path.rs), operation for operation the Python it replaced; the person's plans
        (:meth:`plan`, the intended paths) are made here when it asks for them.
        """
        try:
            pa: Any = p.tolist() if type(p) is np.ndarray else p
            qa: Any = Q.tolist() if type(Q) is np.ndarray else Q
            va: Any = v.tolist() if type(v) is np.ndarray else v
            px, py, pz = pa
            qw, qx, qy, qz = qa
            vx, vy, vz, wx, wy, wz = va
            args = (float(t), float(px), float(py), float(pz), float(qw), float(qx), float(qy), float(qz),
                    float(vx), float(vy), float(vz), float(wx), float(wy), float(wz))  # fmt: skip
        except (TypeError, ValueError) as e:
            raise ValueError(
                f"step: expected t (scalar), p (3,), Q (4,), v (6,) numbers ({e})"
            ) from None
        w: NDArray[np.float64] = np.zeros(6) if out is None else out  # type: ignore[assignment]
        if type(w) is not np.ndarray or w.dtype != np.float64 or w.shape != (6,) or not w.flags.c_contiguous:
            raise ValueError("step: out must be a contiguous float64 array of shape (6,)")
        cue = self._core_step(self, *args, bool(autonomous), w)
        return w, cue

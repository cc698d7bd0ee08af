# Type stubs of the compiled module progauto._core (crates/progauto-py/src/lib.rs).
# Checked against the built extension by `python -m mypy.stubtest progauto._core
# --allowlist tests/stubtest_allowlist.txt` (tests/test_api.py runs it).
#
# Array arguments accept anything numpy converts to real numbers (lists, int or float
# arrays in either memory order); results are fresh float64 arrays. Output arguments
# (`f_tau_out`, `tau_out`, `buf`) must be writable, contiguous float64 arrays.

import os
from collections.abc import Callable, Mapping
from typing import Any, ClassVar, Literal, TypedDict, final, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "Params",
    "CartesianDmp",
    "Controller",
    "StepRecord",
    "TaskSpace",
    "PinocchioTerms",
    "_LoopKernel",
    "_HandImpedance",
    "_OperatorCore",
    "_PathSampler",
    "_set_blas_dgemv",
    "_blas_dgemv_set",
    "_gemv",
    "_wrist_wrench",
    "NATIVE_DYNAMICS",
    "task_space",
    "storage_rate",
    "quaternion_error",
    "signal_length",
    "SIGNALS",
    "MODES",
    "__version__",
]

_F64 = NDArray[np.float64]
_Mode = Literal["Idle", "Free", "Guided", "Autonomous", "Dwell", "Stopped"]

__version__: str
SIGNALS: list[tuple[str, int]]
MODES: list[str]
NATIVE_DYNAMICS: bool

@final
class Params:
    __hash__: ClassVar[None]  # type: ignore[assignment]
    def __new__(
        cls,
        *,
        alpha_y: float = ...,
        beta_y: float = ...,
        alpha_x: float = ...,
        n_kernels: int = ...,
        kernel_overlap: float = ...,
        n_y: float = ...,
        a_tau: float = ...,
        delta: float = ...,
        deadband_position_m: float = ...,
        deadband_orientation_rad: float = ...,
        sync_weights: list[float] | tuple[float, ...] | None = ...,
        sync_law: Literal["phase_rate", "printed"] = ...,
        sync_form: Literal["time_offset", "projection", "paper"] = ...,
        max_speedup: float = ...,
        max_phase_accel: float = ...,
        phase_accel_lin: float = ...,
        phase_accel_ang: float = ...,
        ref_accel_lin: float = ...,
        ref_accel_ang: float = ...,
        ref_wrench_force: float = ...,
        ref_wrench_torque: float = ...,
        sync_speed_gain: float = ...,
        sync_offset_rate: float = ...,
        sync_offset_rate_free: float = ...,
        sync_force_compliance: float = ...,
        sync_torque_compliance: float = ...,
        sync_projection_speed_ref: float = ...,
        r_bar: float = ...,
        theta_bar: float = ...,
        k_vf: float = ...,
        fixtures_enabled: bool = ...,
        lambda_1: float = ...,
        lambda_2: float = ...,
        gamma_1: float = ...,
        gamma_2: float = ...,
        f_r: float = ...,
        f_min: float = ...,
        k_t: float = ...,
        k_r: float = ...,
        kappa_0: float = ...,
        mu_c: float = ...,
        x_bar: float = ...,
        x_t0: float = ...,
        delta_t: float = ...,
        delta_v: float = ...,
        passivity_observer: bool = ...,
        damping_ratio: float = ...,
        d0_translation: float = ...,
        d0_rotation: float = ...,
        damping_update_period: int = ...,
        goal_tolerance_m: float = ...,
        goal_tolerance_rad: float = ...,
        autonomy_exit_kappa: float = ...,
        gripper_dwell_s: float = ...,
        recording_capacity: int = ...,
        max_segments: int = ...,
        null_space_damping: float = ...,
        null_space_stiffness: float = ...,
        singularity_threshold: float = ...,
    ) -> Params: ...
    def replace(
        self,
        *,
        alpha_y: float = ...,
        beta_y: float = ...,
        alpha_x: float = ...,
        n_kernels: int = ...,
        kernel_overlap: float = ...,
        n_y: float = ...,
        a_tau: float = ...,
        delta: float = ...,
        deadband_position_m: float = ...,
        deadband_orientation_rad: float = ...,
        sync_weights: list[float] | tuple[float, ...] | None = ...,
        sync_law: Literal["phase_rate", "printed"] = ...,
        sync_form: Literal["time_offset", "projection", "paper"] = ...,
        max_speedup: float = ...,
        max_phase_accel: float = ...,
        phase_accel_lin: float = ...,
        phase_accel_ang: float = ...,
        ref_accel_lin: float = ...,
        ref_accel_ang: float = ...,
        ref_wrench_force: float = ...,
        ref_wrench_torque: float = ...,
        sync_speed_gain: float = ...,
        sync_offset_rate: float = ...,
        sync_offset_rate_free: float = ...,
        sync_force_compliance: float = ...,
        sync_torque_compliance: float = ...,
        sync_projection_speed_ref: float = ...,
        r_bar: float = ...,
        theta_bar: float = ...,
        k_vf: float = ...,
        fixtures_enabled: bool = ...,
        lambda_1: float = ...,
        lambda_2: float = ...,
        gamma_1: float = ...,
        gamma_2: float = ...,
        f_r: float = ...,
        f_min: float = ...,
        k_t: float = ...,
        k_r: float = ...,
        kappa_0: float = ...,
        mu_c: float = ...,
        x_bar: float = ...,
        x_t0: float = ...,
        delta_t: float = ...,
        delta_v: float = ...,
        passivity_observer: bool = ...,
        damping_ratio: float = ...,
        d0_translation: float = ...,
        d0_rotation: float = ...,
        damping_update_period: int = ...,
        goal_tolerance_m: float = ...,
        goal_tolerance_rad: float = ...,
        autonomy_exit_kappa: float = ...,
        gripper_dwell_s: float = ...,
        recording_capacity: int = ...,
        max_segments: int = ...,
        null_space_damping: float = ...,
        null_space_stiffness: float = ...,
        singularity_threshold: float = ...,
    ) -> Params: ...
    def to_dict(self) -> dict[str, Any]: ...
    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> Params: ...
    def to_json(self) -> str: ...
    @staticmethod
    def from_json(text: str) -> Params: ...
    @staticmethod
    def field_names() -> list[str]: ...
    def __eq__(self, other: object, /) -> bool: ...
    def __reduce__(self) -> tuple[Callable[[str], Params], tuple[str]]: ...
    @property
    def alpha_y(self) -> float: ...
    @property
    def beta_y(self) -> float: ...
    @property
    def alpha_x(self) -> float: ...
    @property
    def n_kernels(self) -> int: ...
    @property
    def kernel_overlap(self) -> float: ...
    @property
    def n_y(self) -> float: ...
    @property
    def a_tau(self) -> float: ...
    @property
    def delta(self) -> float: ...
    @property
    def deadband_position_m(self) -> float: ...
    @property
    def deadband_orientation_rad(self) -> float: ...
    @property
    def sync_weights(self) -> list[float] | None: ...
    @property
    def sync_law(self) -> Literal["phase_rate", "printed"]: ...
    @property
    def max_speedup(self) -> float: ...
    @property
    def max_phase_accel(self) -> float: ...
    @property
    def phase_accel_lin(self) -> float: ...
    @property
    def phase_accel_ang(self) -> float: ...
    @property
    def ref_accel_lin(self) -> float: ...
    @property
    def ref_accel_ang(self) -> float: ...
    @property
    def ref_wrench_force(self) -> float: ...
    @property
    def ref_wrench_torque(self) -> float: ...
    @property
    def sync_speed_gain(self) -> float: ...
    @property
    def sync_offset_rate(self) -> float: ...
    @property
    def sync_offset_rate_free(self) -> float: ...
    @property
    def sync_force_compliance(self) -> float: ...
    @property
    def sync_torque_compliance(self) -> float: ...
    @property
    def sync_projection_speed_ref(self) -> float: ...
    @property
    def sync_form(self) -> Literal["time_offset", "projection", "paper"]: ...
    @property
    def r_bar(self) -> float: ...
    @property
    def theta_bar(self) -> float: ...
    @property
    def k_vf(self) -> float: ...
    @property
    def fixtures_enabled(self) -> bool: ...
    @property
    def lambda_1(self) -> float: ...
    @property
    def lambda_2(self) -> float: ...
    @property
    def gamma_1(self) -> float: ...
    @property
    def gamma_2(self) -> float: ...
    @property
    def f_r(self) -> float: ...
    @property
    def f_min(self) -> float: ...
    @property
    def k_t(self) -> float: ...
    @property
    def k_r(self) -> float: ...
    @property
    def kappa_0(self) -> float: ...
    @property
    def mu_c(self) -> float: ...
    @property
    def x_bar(self) -> float: ...
    @property
    def x_t0(self) -> float: ...
    @property
    def delta_t(self) -> float: ...
    @property
    def delta_v(self) -> float: ...
    @property
    def passivity_observer(self) -> bool: ...
    @property
    def damping_ratio(self) -> float: ...
    @property
    def d0_translation(self) -> float: ...
    @property
    def d0_rotation(self) -> float: ...
    @property
    def damping_update_period(self) -> int: ...
    @property
    @property
    def goal_tolerance_m(self) -> float: ...
    @property
    def goal_tolerance_rad(self) -> float: ...
    @property
    def autonomy_exit_kappa(self) -> float: ...
    @property
    def gripper_dwell_s(self) -> float: ...
    @property
    def recording_capacity(self) -> int: ...
    @property
    def max_segments(self) -> int: ...
    @property
    def null_space_damping(self) -> float: ...
    @property
    def null_space_stiffness(self) -> float: ...
    @property
    def singularity_threshold(self) -> float: ...
    @property
    def m6(self) -> _F64: ...

@final
class CartesianDmp:
    __hash__: ClassVar[None]  # type: ignore[assignment]
    @staticmethod
    def fit(
        t: ArrayLike,
        positions: ArrayLike,
        quaternions: ArrayLike,
        params: Params | None = None,
    ) -> CartesianDmp: ...
    def rollout(
        self,
        p0: ArrayLike,
        q0: ArrayLike,
        dt: float = 0.001,
        duration: float | None = None,
    ) -> tuple[_F64, _F64]: ...
    def reset(self, p0: ArrayLike, q0: ArrayLike) -> None: ...
    def step(self, dt: float, tau: float | None = None) -> tuple[_F64, _F64, _F64, _F64]: ...
    def forcing(self, x: float) -> _F64: ...
    @property
    def phase(self) -> float: ...
    @property
    def tau_s(self) -> float: ...
    @property
    def n_kernels(self) -> int: ...
    @property
    def goal_position(self) -> _F64: ...
    @property
    def goal_orientation(self) -> _F64: ...
    @property
    def start_position(self) -> _F64: ...
    @property
    def start_orientation(self) -> _F64: ...
    @property
    def start_twist(self) -> _F64: ...
    @property
    def weights(self) -> _F64: ...
    def to_json(self) -> str: ...
    @staticmethod
    def from_json(text: str) -> CartesianDmp: ...
    def __eq__(self, other: object, /) -> bool: ...

@final
class StepRecord:
    @property
    def f_tau(self) -> _F64: ...
    @property
    def f_v(self) -> _F64: ...
    @property
    def x_err(self) -> _F64: ...
    @property
    def v_err(self) -> _F64: ...
    @property
    def p_d(self) -> _F64: ...
    @property
    def q_d(self) -> _F64: ...
    @property
    def v_d(self) -> _F64: ...
    @property
    def v_pd(self) -> _F64: ...
    @property
    def a_pd(self) -> _F64: ...
    @property
    def feedforward(self) -> _F64: ...
    @property
    def f_h(self) -> _F64: ...
    @property
    def phase(self) -> float: ...
    @property
    def tau(self) -> float: ...
    @property
    def tau_s(self) -> float: ...
    @property
    def xi(self) -> float: ...
    @property
    def x_t(self) -> float: ...
    @property
    def kappa(self) -> float: ...
    @property
    def zeta(self) -> float: ...
    @property
    def u(self) -> float: ...
    @property
    def beta_r(self) -> float: ...
    @property
    def eta_e(self) -> float: ...
    @property
    def power(self) -> float: ...
    @property
    def dissipation(self) -> float: ...
    @property
    def storage(self) -> float: ...
    @property
    def observer_debit(self) -> float: ...
    @property
    def d_min_eig(self) -> float: ...
    @property
    def gripper_closed(self) -> bool: ...
    @property
    def segment_ended(self) -> bool: ...
    @property
    def autonomy_entered(self) -> bool: ...
    @property
    def autonomy_left(self) -> bool: ...
    @property
    def fit_pending(self) -> bool: ...
    @property
    def recording_full(self) -> bool: ...
    @property
    def fit_dropped(self) -> bool: ...
    @property
    def mode(self) -> _Mode: ...
    @property
    def segment(self) -> int: ...
    @property
    def cycle(self) -> int: ...
    @property
    def singular(self) -> bool: ...
    def to_dict(self) -> dict[str, Any]: ...

@final
class TaskSpace:
    @property
    def lambda_x(self) -> _F64: ...
    @property
    def c_x(self) -> _F64: ...
    @property
    def j_bar(self) -> _F64: ...
    @property
    def coupling(self) -> _F64: ...
    @property
    def v(self) -> _F64: ...
    @property
    def min_eigenvalue(self) -> float: ...
    @property
    def singular(self) -> bool: ...

@final
class PinocchioTerms:
    def __new__(
        cls,
        parents: list[int],
        kinds: list[int],
        axes: ArrayLike,
        placements: ArrayLike,
        inertias: ArrayLike,
        armature: ArrayLike,
        frame_joint: int,
        frame_placement: ArrayLike,
        gravity: ArrayLike,
    ) -> PinocchioTerms: ...
    @property
    def n(self) -> int: ...
    def compute(self, q: ArrayLike, qd: ArrayLike) -> None: ...
    def reset_sign(self) -> None: ...
    @property
    def M(self) -> _F64: ...
    @property
    def C(self) -> _F64: ...
    @property
    def g(self) -> _F64: ...
    @property
    def J(self) -> _F64: ...
    @property
    def Jdot(self) -> _F64: ...
    @property
    def p(self) -> _F64: ...
    @property
    def quat(self) -> _F64: ...

@final
class _LoopKernel:
    """Private to progauto.sim (SimConfig.native_loop)."""

    def __new__(
        cls,
        controller: Controller,
        terms: PinocchioTerms,
        model: Any,
        data: Any,
        lib_path: str,
        views: dict[str, Any],
        gear: list[float] | None,
        ee_body: int,
        gravity: tuple[float, float, float],
        ended_col: int,
        track_unmodelled: bool,
    ) -> _LoopKernel: ...
    def set_payload(self, body: int, mass: float, tare_mass: float, tare_com: tuple[float, float, float]) -> None: ...
    def step(self, k: int, t: float, dt: float) -> int: ...
    def set_timing(self, on: bool) -> None: ...
    def timing(self) -> tuple[int, list[tuple[str, float]]] | None: ...
    def run(
        self,
        k: int,
        k_end: int,
        t: float,
        dt: float,
        core: _OperatorCore,
        operator: Any,
        teaching: bool,
        t_teach: float,
        let_go_at: float,
        track_gripper: bool,
        plant_closed: bool,
        watch_autonomy: bool,
        stop_cycle: int,
        progress_every: int,
    ) -> tuple[int, float, int, bool]: ...

@final
class _HandImpedance:
    """Private (tests): the simulated person's hand arithmetic alone."""

    def __new__(
        cls,
        k: float,
        d: float,
        kr: float,
        dr: float,
        ty: float,
        vref2: float,
        wref2: float,
        rest_yield: float,
        inv_pace_f: float,
        pace_lo: float,
        pace_hi: float,
    ) -> _HandImpedance: ...
    def wrench(
        self,
        sample: tuple[float, ...],
        s: float,
        rest_t1: float,
        rest_t2: float,
        g: float,
        al: float,
        alpha_p: float,
        r: float,
        adapt_pace: bool,
        yp: tuple[float, float, float],
        yr: tuple[float, float, float],
        px: float,
        py: float,
        pz: float,
        qw: float,
        qx: float,
        qy: float,
        qz: float,
        vx: float,
        vy: float,
        vz: float,
        wx: float,
        wy: float,
        wz: float,
    ) -> list[float]: ...

@final
class _PathSampler:
    """Private to progauto.trajectory (MinJerkPath.sample, progauto-sim's path)."""

    def __new__(
        cls, times: _F64, mats: _F64, bases: _F64, end_position: list[float], stop_at_via: bool
    ) -> _PathSampler: ...
    def sample(self, t: float) -> list[float]: ...

@final
class _OperatorCore:
    """Private to progauto.operator (the simulated person's per-step state machine)."""

    def __new__(
        cls,
        hand: list[float],
        behaviour: list[float],
        ends_p: list[list[float]],
        ends_q: list[list[float]],
        modification: tuple[int, int, float] | None,
    ) -> _OperatorCore: ...
    def step(
        self,
        host: Any,
        t: float,
        px: float,
        py: float,
        pz: float,
        qw: float,
        qx: float,
        qy: float,
        qz: float,
        vx: float,
        vy: float,
        vz: float,
        wx: float,
        wy: float,
        wz: float,
        autonomous: bool,
        out: _F64,
    ) -> bool: ...
    def start_modified_rest(self, host: Any, t: float, p: list[float], q: list[float], v: list[float]) -> None: ...
    def set_cycle_segment(self, cycle: int, segment: int) -> None: ...
    def events_since(self, start: int) -> list[tuple[float, str, int, int]]: ...
    @property
    def mode(self) -> str: ...
    @property
    def cycle(self) -> int: ...
    @property
    def segment(self) -> int: ...
    @property
    def pace(self) -> float: ...
    @property
    def path_time(self) -> float: ...
    @property
    def lag(self) -> float: ...
    @property
    def insisting(self) -> bool: ...
    @property
    def push_start_time(self) -> float | None: ...
    @property
    def last(self) -> tuple[list[float], list[float], list[float]] | None: ...

def _set_blas_dgemv(address: int, ilp64: bool) -> bool:
    """Private to progauto._blas (numpy's cblas_dgemv for the native code)."""

def _blas_dgemv_set() -> bool:
    """Private to progauto._blas."""

def _gemv(m: _F64, x: _F64) -> _F64:
    """Private (tests): y = m x through the native code's gemv."""

def _wrist_wrench(
    w_person: tuple[float, ...] | list[float],
    p: list[float],
    r: list[float],
    gravity: tuple[float, float, float],
    held_com: list[float] | None,
    held_mass: float,
    tare_mass: float,
    tare_com: list[float],
) -> list[float]:
    """Private to progauto.plant (the wrist sensor's model, progauto-sim)."""

@final
class Controller:
    def __new__(cls, params: Params | None = None) -> Controller: ...
    def step(
        self,
        dt: float,
        p: ArrayLike,
        q: ArrayLike,
        v: ArrayLike,
        f_h: ArrayLike,
        lambda_x: ArrayLike,
        c_x: ArrayLike,
    ) -> StepRecord: ...
    def step_into(
        self,
        dt: float,
        p: ArrayLike,
        q: ArrayLike,
        v: ArrayLike,
        f_h: ArrayLike,
        lambda_x: ArrayLike,
        c_x: ArrayLike,
        f_tau_out: _F64,
    ) -> None: ...
    def step_robot(
        self,
        dt: float,
        p: ArrayLike,
        q: ArrayLike,
        f_h: ArrayLike,
        m: ArrayLike,
        c: ArrayLike,
        j: ArrayLike,
        j_dot: ArrayLike,
        q_dot: ArrayLike,
        tau_out: _F64,
        q_joint: ArrayLike | None = None,
    ) -> None: ...
    def set_null_space_posture(self, q_rest: ArrayLike | None = None) -> None: ...
    def set_torque_limits(self, max_torque: ArrayLike | None = None, max_rate: ArrayLike | None = None) -> None: ...
    @property
    def torque_clipped(self) -> bool: ...
    @property
    def clip_wrench(self) -> NDArray[np.float64]: ...
    @overload
    def task_force(self, tau: ArrayLike, out: None = None) -> NDArray[np.float64]: ...
    @overload
    def task_force(self, tau: ArrayLike, out: _F64) -> None: ...
    @overload
    def unmodelled_wrench(
        self,
        q_dot_next: ArrayLike,
        dt: float,
        applied: ArrayLike | None = None,
        constraint: ArrayLike | None = None,
        out: None = None,
    ) -> NDArray[np.float64]: ...
    @overload
    def unmodelled_wrench(
        self,
        q_dot_next: ArrayLike,
        dt: float,
        applied: ArrayLike | None,
        constraint: ArrayLike | None,
        out: _F64,
    ) -> None: ...
    @overload
    def unmodelled_wrench(
        self,
        q_dot_next: ArrayLike,
        dt: float,
        applied: ArrayLike | None = None,
        constraint: ArrayLike | None = None,
        *,
        out: _F64,
    ) -> None: ...
    def last_record(self) -> StepRecord: ...
    def record_into(self, buf: _F64) -> None: ...
    def start_teaching(self, n_segments: int, gripper_closed: bool = False) -> None: ...
    def start_autonomous(self) -> None: ...
    def cue(self) -> None: ...
    def discard(self) -> None: ...
    def stop(self) -> None: ...
    def resume(self) -> None: ...
    def reset(self) -> None: ...
    def fit_pending(self) -> int | None: ...
    def set_payload_tare(self, tare: ArrayLike) -> None: ...
    @property
    def payload_tare(self) -> _F64: ...
    def skill_json(self) -> str: ...
    def load_skill_json(self, text: str) -> None: ...
    def save_skill(self, path: str | os.PathLike[str]) -> None: ...
    def load_skill(self, path: str | os.PathLike[str]) -> None: ...
    def segment_dmp(self, index: int) -> CartesianDmp | None: ...
    @property
    def params(self) -> Params: ...
    @property
    def mode(self) -> _Mode: ...
    @property
    def kappa(self) -> float: ...
    @property
    def tank_level(self) -> float: ...
    @property
    def gripper_closed(self) -> bool: ...
    @property
    def has_pending_fit(self) -> bool: ...
    @property
    def segment(self) -> int: ...
    @property
    def cycle(self) -> int: ...
    @property
    def autonomous(self) -> bool: ...
    @property
    def n_segments(self) -> int: ...
    def state_fingerprint(self) -> str: ...

def task_space(
    m: ArrayLike,
    c: ArrayLike,
    j: ArrayLike,
    j_dot: ArrayLike,
    q_dot: ArrayLike,
    params: Params | None = None,
) -> TaskSpace: ...

class _StorageRate(TypedDict):
    storage: float
    dv_dt: float
    bound: float
    kinetic: float
    potential: float
    tank: float
    beta_r: float
    f_tau: _F64

def storage_rate(
    *,
    lambda_x: ArrayLike,
    c_x: ArrayLike,
    x_err: ArrayLike,
    q_e: ArrayLike,
    v_err: ArrayLike,
    kappa: float,
    x_t: float,
    f_h: ArrayLike,
    v_pd: ArrayLike,
    a_pd: ArrayLike,
    params: Params | None = None,
) -> _StorageRate: ...
def quaternion_error(q: ArrayLike, q_d: ArrayLike) -> _F64: ...
def signal_length() -> int: ...

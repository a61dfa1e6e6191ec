"""Onboard software parameters: the paper's controller gains (eq. 15), the altitude sliding mode
(eqs. 17-19, corrected), limits, the state estimator's gains, and the commander's (flight
modes, failsafes, auto modes).

Shared by the simulated vehicle (its 1 kHz kernels read these as numpy records), the MAVLink
endpoint (every field with a `px4_name` is a MAVLink parameter) and the Hummingbird bridge,
which runs the same outer loops. Values are the paper's where it gives them; the choices for
what it leaves open are explained field by field and in `docs/calibration.md`.

A parameter table: one declaration per parameter, with its unit, bounds and source.
"""

from __future__ import annotations

from dataclasses import dataclass

from common.param_schema import param, validate

__all__ = ["CommanderParams", "ControllerGains", "EstimatorGains"]

PAPER = "Dong et al., eq. 15 and Sec. IV"


@dataclass(frozen=True)
class ControllerGains:
    """The cascade of eq. 15 (rate P, attitude P, speed PID, position PID) plus altitude SMC.

    PID loops use the paper's ideal form K (1 + 1/(Ti s) + Td s) on the error, with a first-order
    derivative filter of time constant Td/N, conditional-integration anti-windup and output limits.
    """

    SECTION = "controller"

    # Rate loop (R) and the rate subsystem it drives
    rate_p: float = param(
        10.0,
        "1",
        "rate loop P gain K_rp (roll, pitch)",
        gt=0,
        max=100,
        source=PAPER + " (root locus)",
        px4_name="HB_RATE_P",
    )
    yaw_rate_p: float = param(
        10.0,
        "1",
        "yaw rate loop P gain",
        gt=0,
        max=100,
        source="chosen: same as K_rp",
        px4_name="HB_YAWRATE_P",
    )
    rate_effectiveness: float = param(
        19.0,
        "rad/s^2",
        "angular acceleration per unit of rate-loop output (K_a of eq. 12); "
        "the low-level processor scales its torque command by this times the nominal inertia",
        gt=0,
        max=200,
        source="paper eq. 12 (mean of Table I)",
        px4_name="HB_RATE_KA",
    )
    rate_max_deg: float = param(
        200.0,
        "deg/s",
        "roll and pitch rate setpoint limit",
        gt=0,
        max=1000,
        source="chosen (PX4 default 220)",
        px4_name="MC_ROLLRATE_MAX",
    )
    yaw_rate_max_deg: float = param(
        90.0,
        "deg/s",
        "yaw rate setpoint limit",
        gt=0,
        max=500,
        source="chosen",
        px4_name="MC_YAWRATE_MAX",
    )

    # Attitude loop (A) and heading hold
    att_p: float = param(
        12.0,
        "1/s",
        "attitude loop P gain K_ap (roll, pitch)",
        gt=0,
        max=100,
        source=PAPER + " (root locus)",
        px4_name="HB_ATT_P",
    )
    yaw_p: float = param(
        2.0,
        "1/s",
        "heading hold P gain (the paper leaves yaw open)",
        gt=0,
        max=20,
        source="chosen",
        px4_name="MC_YAW_P",
    )
    tilt_max_deg: float = param(
        35.0,
        "deg",
        "tilt limit on the speed loop's attitude command",
        gt=0,
        max=51.2,
        source="chosen; AscTec stick full scale 51.2 deg",
        px4_name="MPC_TILTMAX_AIR",
    )

    # Speed loop (S): attitude command [rad] from horizontal speed error [m/s]
    vel_p: float = param(
        0.24,
        "rad/(m/s)",
        "speed PID gain K_ps",
        min=0,
        max=5,
        source=PAPER + " (Z-N from K_cr 0.4, T_cr 2.5 s)",
        px4_name="HB_VEL_P",
    )
    vel_ti: float = param(
        1.25, "s", "speed PID integral time T_is", gt=0, max=1e4, source=PAPER, px4_name="HB_VEL_TI"
    )
    vel_td: float = param(
        0.31,
        "s",
        "speed PID derivative time T_ds",
        min=0,
        max=100,
        source=PAPER,
        px4_name="HB_VEL_TD",
    )
    vel_i_max_deg: float = param(
        12.0,
        "deg",
        "limit of the speed integrator's contribution",
        min=0,
        max=51.2,
        source="chosen",
        px4_name="HB_VEL_IMAX",
    )
    vel_xy_max: float = param(
        6.0,
        "m/s",
        "horizontal speed setpoint limit",
        gt=0,
        max=20,
        source="model notes: 5-6 m/s matches the flights",
        px4_name="MPC_XY_VEL_MAX",
    )

    # Position loop (P): horizontal speed setpoint [m/s] from position error [m]
    pos_p: float = param(
        0.7,
        "1/s",
        "position PID gain K_pp",
        min=0,
        max=10,
        source=PAPER + " (Z-N)",
        px4_name="HB_POS_P",
    )
    pos_ti: float = param(
        2.3,
        "s",
        "position PID integral time T_ip",
        gt=0,
        max=1e4,
        source=PAPER,
        px4_name="HB_POS_TI",
    )
    pos_td: float = param(
        0.28,
        "s",
        "position PID derivative time T_dp",
        min=0,
        max=100,
        source=PAPER,
        px4_name="HB_POS_TD",
    )
    pos_i_max: float = param(
        1.0,
        "m/s",
        "limit of the position integrator's contribution",
        min=0,
        max=10,
        source="chosen",
        px4_name="HB_POS_IMAX",
    )
    d_filter_n: float = param(
        10.0,
        "1",
        "derivative filter: time constant Td/N",
        gt=0,
        max=1000,
        source="chosen (classic N = 10)",
        px4_name="HB_PID_DN",
    )

    # Altitude sliding mode (eqs. 17-19 with z_r_ddot in eq. 19, see model notes)
    alt_c1: float = param(
        1.0,
        "1/s",
        "sliding surface slope c1 (error decay rate on the surface)",
        gt=0,
        max=20,
        source="chosen: step settles in ~4 s (paper: delay < 7 s)",
        px4_name="HB_ALT_C1",
    )
    alt_k1: float = param(
        1.5,
        "1/s",
        "exponential reaching gain k1",
        gt=0,
        max=50,
        source="chosen",
        px4_name="HB_ALT_K1",
    )
    alt_eps: float = param(
        0.5,
        "m/s^2",
        "constant reaching gain eps1",
        min=0,
        max=20,
        source="chosen: covers 5% thrust-model error",
        px4_name="HB_ALT_EPS",
    )
    alt_phi: float = param(
        0.25,
        "m/s",
        "boundary layer width on s1 (sat(s1/phi) replaces sgn)",
        gt=0,
        max=10,
        source="chosen against chattering",
        px4_name="HB_ALT_PHI",
    )
    alt_pure_sign: bool = param(
        False,
        "",
        "use the paper's pure sgn(s1) instead of the boundary layer (chatters)",
        source="paper eq. 18",
        px4_name="HB_ALT_SGN",
    )
    vel_z_max_up: float = param(
        1.5,
        "m/s",
        "climb speed limit (limits c1 (z_r - z) on s1)",
        gt=0,
        max=10,
        source="chosen",
        px4_name="MPC_Z_VEL_MAX_UP",
    )
    vel_z_max_down: float = param(
        1.0,
        "m/s",
        "descent speed limit",
        gt=0,
        max=10,
        source="chosen",
        px4_name="MPC_Z_VEL_MAX_DN",
    )
    acc_z_max: float = param(
        4.0,
        "m/s^2",
        "limit of the commanded vertical acceleration",
        gt=0,
        max=30,
        source="chosen",
        px4_name="MPC_ACC_UP_MAX",
    )

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class EstimatorGains:
    """Complementary filters fusing IMU, barometer, magnetometer and GPS (see `sim.estimator`)."""

    SECTION = "estimator"

    att_acc_gain: float = param(
        0.3,
        "rad/s",
        "attitude correction gain from the gravity direction (Mahony k_P)",
        min=0,
        max=20,
        source="chosen",
        px4_name="HB_EST_ACC_K",
    )
    att_mag_gain: float = param(
        0.3,
        "rad/s",
        "heading correction gain from the magnetometer",
        min=0,
        max=20,
        source="chosen",
        px4_name="HB_EST_MAG_K",
    )
    gyro_bias_gain: float = param(
        0.02,
        "rad/s^2",
        "gyro bias learning gain (Mahony k_I); "
        "with att_acc_gain as k_P the bias loop is critically damped",
        min=0,
        max=5,
        source="chosen: k_I = (k_P / 2)^2",
        px4_name="HB_EST_BIAS_K",
    )
    alt_crossover: float = param(
        1.5,
        "rad/s",
        "baro/accelerometer complementary crossover",
        gt=0,
        max=50,
        source="chosen",
        px4_name="HB_EST_ALT_W",
    )
    xy_pos_gain: float = param(
        2.0,
        "1/s",
        "GPS position correction gain",
        min=0,
        max=50,
        source="chosen",
        px4_name="HB_EST_XY_KP",
    )
    xy_vel_gain: float = param(
        10.0,
        "1/s",
        "GPS velocity correction gain; with the GPS "
        "latency it sets the attitude-to-speed delay L of eq. 13",
        min=0,
        max=50,
        source="calibrated, docs/calibration.md",
        px4_name="HB_EST_XY_KV",
    )

    def __post_init__(self) -> None:
        validate(self)


PX4 = "PX4 name and meaning"


@dataclass(frozen=True)
class CommanderParams:
    """Flight modes, arming, failsafes and the auto modes (PX4's commander and navigator).

    Names are PX4's so that MAVSDK, MAVProxy and QGroundControl read and set them as on PX4;
    values are chosen for a 0.5 kg vehicle on a small field where PX4's defaults are for
    larger ones (PX4's take-off altitude is 2.5 m, its return altitude 60 m).
    """

    SECTION = "commander"

    offboard_loss_timeout: float = param(
        1.0,
        "s",
        "offboard setpoints older than this are lost: the vehicle fails safe",
        min=0.05,
        max=60,
        source=PX4 + ", default",
        px4_name="COM_OF_LOSS_T",
    )
    offboard_loss_action: int = param(
        4,
        "1",
        "after the hold, on offboard loss: 0 position "
        "hold, 3 return, 4 land, 5 hold, 6 terminate, 7 disarm",
        min=0,
        max=7,
        source="PX4 name; PX4's default 0 needs R/C, this vehicle has none",
        px4_name="COM_OBL_RC_ACT",
    )
    failsafe_hold_time: float = param(
        5.0,
        "s",
        "hold this long before the failsafe action",
        min=0,
        max=60,
        source=PX4 + ", default",
        px4_name="COM_FAIL_ACT_T",
    )
    position_loss_action: int = param(
        0,
        "1",
        "position estimate lost in flight: 0 level and hold height, then land after "
        "COM_FAIL_ACT_T; 1 land level; 2 hand over to the R/C pilot (if any, else land)",
        min=0,
        max=2,
        source="PX4 name, 0 and 1 as PX4; 2 this project's, for the bridge's safety pilot",
        px4_name="COM_POSCTL_NAVL",
    )
    disarm_after_land: float = param(
        2.0,
        "s",
        "disarm this long after landing (0: never)",
        min=0,
        max=60,
        source=PX4 + ", default",
        px4_name="COM_DISARM_LAND",
    )
    disarm_preflight: float = param(
        10.0,
        "s",
        "disarm if armed this long without taking off (0: never)",
        min=0,
        max=60,
        source=PX4 + ", default",
        px4_name="COM_DISARM_PRFLT",
    )
    takeoff_altitude: float = param(
        2.5,
        "m",
        "take-off height above home (minimum for NAV_TAKEOFF)",
        min=0.5,
        max=50,
        source=PX4 + ", default",
        px4_name="MIS_TAKEOFF_ALT",
    )
    return_altitude: float = param(
        8.0,
        "m",
        "return height above home",
        min=1,
        max=100,
        source="chosen (PX4: 60 m)",
        px4_name="RTL_RETURN_ALT",
    )
    takeoff_speed: float = param(
        1.0,
        "m/s",
        "climb speed in take-off",
        gt=0,
        max=5,
        source="chosen (PX4: 1.5)",
        px4_name="MPC_TKO_SPEED",
    )
    land_speed: float = param(
        0.5,
        "m/s",
        "descent speed in landing",
        gt=0,
        max=3,
        source="chosen (PX4: 0.7)",
        px4_name="MPC_LAND_SPEED",
    )
    cruise_speed: float = param(
        2.0,
        "m/s",
        "speed of missions, returns and repositions",
        gt=0,
        max=15,
        source="chosen (PX4: 5)",
        px4_name="MPC_XY_CRUISE",
    )
    auto_accel: float = param(
        1.0,
        "m/s^2",
        "acceleration of auto-mode moves",
        gt=0,
        max=10,
        source="chosen",
        px4_name="MPC_ACC_HOR",
    )
    acceptance_radius: float = param(
        0.5,
        "m",
        "a waypoint is reached this close",
        gt=0,
        max=50,
        source="chosen (PX4: 10)",
        px4_name="NAV_ACC_RAD",
    )
    battery_warn: float = param(
        0.25,
        "1",
        "low battery warning below this charge",
        min=0,
        max=1,
        source=PX4 + " (0.15)",
        px4_name="BAT_LOW_THR",
    )
    battery_critical: float = param(
        0.15,
        "1",
        "no arming and return below this charge",
        min=0,
        max=1,
        source=PX4 + " (0.07)",
        px4_name="BAT_CRIT_THR",
    )
    battery_emergency: float = param(
        0.07,
        "1",
        "land at once below this charge",
        min=0,
        max=1,
        source=PX4 + " (0.05)",
        px4_name="BAT_EMERGEN_THR",
    )
    geofence_radius: float = param(
        100.0,
        "m",
        "horizontal distance from home that triggers a return (0: off)",
        min=0,
        max=10000,
        source="PX4 name",
        px4_name="GF_MAX_HOR_DIST",
    )
    geofence_height: float = param(
        30.0,
        "m",
        "height above home that triggers a return (0: off)",
        min=0,
        max=1000,
        source="PX4 name",
        px4_name="GF_MAX_VER_DIST",
    )

    def __post_init__(self) -> None:
        validate(self)

"""The paper's numbers in one place: gains, poles, limits, noise, horizons and its results.

Zhuo, Huang, Wu, Jiang, "Force Allocation Control for Redundant-Torso Biomimetic Quadrupeds via
Virtual Force and Fully Actuated System Approach" (``shared/paper/vf-fasa-paper.txt``). Section IV
gives the design parameters, section V and Table III the results that ``vffasa reproduce`` and
``vffasa bench`` compare with. The modules that use a number import it from here (the older names
— :data:`vffasa.fasa.PAPER_POLES`, :data:`vffasa.controllers.pd.PAPER_KP`, ... — are these
objects, re-exported).

Vectors over the state are in the paper's order ``[roll, pitch, yaw, px, py, pz, q_f1, q_h1]``
(angles [rad], positions [m]); :func:`vffasa.controllers._common.torso_repeat` extends them to
robots with other torso joint counts.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "ALLOCATOR_CONE_MARGIN",
    "CONTROLLER_PARAMS",
    "CRAWL_PERIOD",
    "CRAWL_STRIDE",
    "DCPD_KD",
    "DT",
    "FAULT_RESULTS",
    "FOOT_FORCE_MAX",
    "MFPD_KD",
    "MPC_CONTROL_HORIZON",
    "MPC_HORIZON",
    "MU",
    "NOISE_LEVELS",
    "NOISE_STD",
    "PD_KP",
    "POLES",
    "PUSH_FOOT_FORCES",
    "RESULTS",
    "STEP_MEAN_MS",
    "TORSO_TORQUE_MAX",
    "VFFASA_WITHIN_4MS_PCT",
]

# --------------------------------------------------------------------------- design (section IV)

#: The 16 poles [1/s] of VF-FASA (section IV): ``F = diag(POLES)``. Coordinate i of the paper
#: order gets the pair (POLES[i], POLES[i + 8]) (eq. 14). Read-only.
POLES: np.ndarray = -np.array(
    [
        *(41.13, 20.80, 32.58, 15.51, 15.21, 15.42, 30.57, 25.30),
        *(33.19, 27.79, 31.63, 32.13, 32.12, 32.13, 35.70, 34.82),
    ]
)
POLES.setflags(write=False)

#: Proportional gains of both PD baselines: [N m/rad ×3, N/m ×3, N m/rad ×2].
PD_KP: tuple[float, ...] = (120.0, 120.0, 140.0, 3000.0, 2800.0, 5200.0, 110.0, 110.0)
#: MF-PD derivative gains: [N m s/rad ×3, N s/m ×3, N m s/rad ×2].
MFPD_KD: tuple[float, ...] = (10.0, 10.0, 10.0, 300.0, 300.0, 800.0, 10.0, 10.0)
#: DC-PD derivative gains (p_z differs from MF-PD's).
DCPD_KD: tuple[float, ...] = (10.0, 10.0, 10.0, 300.0, 300.0, 400.0, 10.0, 10.0)

#: Fixed simulation time step [s] (section IV).
DT = 0.002

#: Ground friction coefficient μ (eq. 31).
MU = 0.5
#: How far inside the ground's friction cone the allocator's cone sits, as a fraction of μ
#: (:func:`vffasa.experiment.allocator_mu`): 0, the paper allocates with the ground's μ = 0.5.
ALLOCATOR_CONE_MARGIN = 0.0
#: Largest normal foot force f_max [N] (eq. 31).
FOOT_FORCE_MAX = 300.0
#: Largest torso joint torque magnitude τ_max [N m] (eq. 31).
TORSO_TORQUE_MAX = 100.0

#: VF-MPC's prediction horizon Np [control steps].
MPC_HORIZON = 8
#: VF-MPC's control horizon Nc [control steps] (free moves, ≤ Np).
MPC_CONTROL_HORIZON = 3

#: Multipliers of :data:`NOISE_STD` for the noise levels (``high`` is the paper's).
NOISE_LEVELS: dict[str, float] = {"none": 0.0, "low": 0.1, "high": 1.0}
#: Measurement noise standard deviations at the ``high`` level (section IV), SI units.
NOISE_STD: dict[str, float] = {
    "foot_position": 0.005,  # [m]
    "contact_force": 2.0,  # [N]
    "joint_torque": 1.0,  # [N m]
    "base_attitude": math.radians(1.0),  # [rad]
    "base_position": 0.010,  # [m]
    "torso_angle": math.radians(0.1),  # [rad]
}

#: Controller parameters of the paper's simulation (section IV): the model-based controllers use
#: the diagonal of M; gains and poles are the defaults above.
CONTROLLER_PARAMS: dict[str, dict[str, Any]] = {
    "vf-fasa": {"diagonal_inertia": True},
    "mf-pd": {},
    "dc-pd": {"diagonal_inertia": True},
    "vf-mpc": {"diagonal_inertia": True},
}

#: The static crawl (section V.C, Fig. 7(e)): gait period [s] and stride [m].
CRAWL_PERIOD = 2.4
CRAWL_STRIDE = 0.22

# --------------------------------------------------------------------------- results (section V)

#: Section V and Table III, per metric and controller (None where the paper gives no number):
#: times [s], lengths [mm], angles [deg], step times [ms], shares [%].
RESULTS: dict[str, dict[str, float | None]] = {
    "rise_time_s": {"vf-fasa": 0.436, "mf-pd": None, "dc-pd": None, "vf-mpc": 0.942},
    "settling_time_s": {"vf-fasa": 0.436, "mf-pd": 0.832, "dc-pd": None, "vf-mpc": 0.942},
    "final_pz_mm": {"vf-fasa": 200.0, "mf-pd": 167.0, "dc-pd": None, "vf-mpc": 185.0},
    "peak_py_mm": {"vf-fasa": 54.2, "mf-pd": 87.7, "dc-pd": 89.2, "vf-mpc": None},
    "recovery_s": {"vf-fasa": 0.3, "mf-pd": 0.33, "dc-pd": 0.32, "vf-mpc": None},
    "roll_overshoot_deg": {"vf-fasa": 15.8, "mf-pd": 11.3, "dc-pd": 15.1, "vf-mpc": 7.7},
    "roll_recovery_s": {"vf-fasa": 0.2, "mf-pd": 0.26, "dc-pd": 0.37, "vf-mpc": 0.26},
    "step_mean_ms": {"vf-fasa": 3.143, "mf-pd": 0.207, "dc-pd": 3.135, "vf-mpc": 808.509},
    "step_std_ms": {"vf-fasa": 0.539, "mf-pd": 0.038, "dc-pd": 0.531, "vf-mpc": 560.166},
    "within_4ms_pct": {"vf-fasa": 92.7, "mf-pd": 100.0, "dc-pd": 92.9, "vf-mpc": 0.0},
}

#: Fault tolerance (section V.C): right-front vertical force [N] and peak τ_f1 [N m] at W = I and
#: with those weights raised to 100, and the reductions [%].
FAULT_RESULTS: dict[str, float] = {
    "rf_fz_nominal_n": 175.0,
    "rf_fz_weighted_n": 2.45,
    "rf_fz_reduction_pct": 98.6,
    "tau_f1_peak_nominal_nm": 12.1,
    "tau_f1_peak_weighted_nm": 4.6,
    "tau_f1_peak_reduction_pct": 62.0,
}

#: Section V.A: front foot vertical forces during the push [N] (read off the text,
#: "approximately").
PUSH_FOOT_FORCES: dict[str, float] = {"lf_fz_max_n": 80.0, "rf_fz_min_n": 15.0}

#: Table III: mean control step time [ms] (MATLAB, Intel i7-9700).
STEP_MEAN_MS: dict[str, float] = {
    name: value for name, value in RESULTS["step_mean_ms"].items() if value is not None
}
#: Table III: share of VF-FASA's control cycles within 250 Hz (4 ms) [%].
VFFASA_WITHIN_4MS_PCT = 92.7

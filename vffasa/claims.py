"""The paper's five claims of section V and how each is judged on a reproduction's runs.

A claim is judged on one allocator at low noise, from run metrics
(:func:`vffasa.metrics.run_metrics`) keyed "controller/allocator/noise" and the fault runs'
reductions; a controller that never reaches a threshold counts as infinitely slow, a run that
fell as failing the claim. :mod:`vffasa.reproduce` judges its grid with it, :mod:`vffasa.claim_map`
every cell of the claim map.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

__all__ = ["CLAIMS", "better", "judge_claims"]

#: The paper's claims and how each is judged.
CLAIMS = {
    "faster_standing_than_mfpd_and_vfmpc": (
        "VF-FASA reaches p_z within 1 mm of 200 mm sooner than MF-PD and VF-MPC (a controller "
        "that never gets there counts as infinitely slow)"
    ),
    "smaller_push_deviation_than_pds": (
        "VF-FASA's peak |p_y| under the 100 N push is smaller than MF-PD's and DC-PD's"
    ),
    "lower_attitude_rmse_than_pds": (
        "VF-FASA's tracking RMSE of roll, pitch and yaw is each lower than MF-PD's and DC-PD's"
    ),
    "rf_unloading_ge_95pct": "raising the right-front weights to 100 cuts its f_z by ≥ 95 %",
    "torso_torque_reduction": "raising the torso weights to 100 lowers the peak |τ_f1|",
}

#: The controllers the claims compare.
JUDGED = ("vf-fasa", "mf-pd", "dc-pd")


def better(a: float | None, b: float | None) -> bool:
    """Whether a < b, where None means 'never' (infinitely large)."""
    if a is None:
        return False
    return b is None or a < b


def judge_claims(
    runs: Mapping[str, Mapping[str, Any]],
    fault: Mapping[str, Any],
    allocator: str,
    vf_fasa: str = "vf-fasa",
) -> dict[str, bool | None]:
    """True/False for each of the paper's claims on one allocator at low noise (see CLAIMS).

    Args:
        runs: Metrics by "controller/allocator/noise".
        fault: Fault reductions by "scenario/allocator" (or "scenario/variant/allocator").
        allocator: "pinv" or "qp".
        vf_fasa: Key of the VF-FASA runs to judge (the paper's diagonal model, or FULL_M).
    """

    def m(ctrl: str) -> Mapping[str, Any]:
        key = vf_fasa if ctrl == "vf-fasa" else ctrl
        return runs.get(f"{key}/{allocator}/low", {})

    def ok(ctrl: str) -> bool:
        return m(ctrl).get("status") == "ok"

    def get(ctrl: str, section: str, key: str) -> Any:
        return (m(ctrl).get(section) or {}).get(key)

    out: dict[str, bool | None] = {}
    if all(c in {k.split("/")[0] for k in runs} for c in ("vf-fasa", "mf-pd", "vf-mpc")):
        vf = get("vf-fasa", "standing", "rise_time_s") if ok("vf-fasa") else None
        out["faster_standing_than_mfpd_and_vfmpc"] = better(
            vf, get("mf-pd", "standing", "rise_time_s")
        ) and better(vf, get("vf-mpc", "standing", "rise_time_s"))
    if all(c in {k.split("/")[0] for k in runs} for c in ("vf-fasa", "mf-pd", "dc-pd")):
        vf_py = get("vf-fasa", "push", "peak_py_mm") if ok("vf-fasa") else None
        out["smaller_push_deviation_than_pds"] = all(
            better(vf_py, get(c, "push", "peak_py_mm") if ok(c) else None)
            for c in ("mf-pd", "dc-pd")
        )
        rm = {c: (get(c, "tracking", "rmse") or {}) if ok(c) else {} for c in JUDGED}
        out["lower_attitude_rmse_than_pds"] = bool(rm["vf-fasa"]) and all(
            better(rm["vf-fasa"].get(k), rm[c].get(k))
            for c in ("mf-pd", "dc-pd")
            for k in ("roll_deg", "pitch_deg", "yaw_deg")
        )
    prefix = "" if vf_fasa == "vf-fasa" else f"{vf_fasa}/"
    leg = fault.get(f"fault-leg/{prefix}{allocator}", {})
    torso = fault.get(f"fault-torso/{prefix}{allocator}", {})
    if leg:
        red = leg.get("rf_fz_reduction_pct")
        out["rf_unloading_ge_95pct"] = red is not None and red >= 95.0
    if torso:
        red = torso.get("tau_f1_peak_reduction_pct")
        out["torso_torque_reduction"] = red is not None and red > 0.0
    return out

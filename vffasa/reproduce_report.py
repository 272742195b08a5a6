"""The report of ``vffasa reproduce``: ``report.md`` from the metrics of its runs.

Every table shows the paper's value beside ours, for each reading of Table II; the Verdict
section gives each claim (:mod:`vffasa.claims`) with the numbers it rests on.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from typing import Any

from vffasa.claims import CLAIMS
from vffasa.reproduce_setup import (
    ALLOCATORS,
    CONTROLLERS,
    FULL_M,
    LABELS,
    NOISES,
    OBSERVER,
    PAPER,
    PAPER_FAULT,
    READING_TEXT,
    REPORT_ROWS,
)
from vffasa.table2 import PAPER_PUSH_FORCES

__all__ = ["claim_reasons", "render_report", "render_schedule"]


def _fault_runs(reading: Mapping[str, Any]) -> Mapping[str, Any]:
    return reading["fault"].get("runs", {})


def _fmt(x: Any, digits: int = 3) -> str:
    if x is None:
        return "—"
    if isinstance(x, Mapping):
        return ", ".join(f"{k} {_fmt(v, digits)}" for k, v in x.items())
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        if not math.isfinite(x):
            return "—"
        return f"{x:.{digits}g}" if abs(x) < 1000 else f"{x:.0f}"
    return str(x)


def _metric(m: Mapping[str, Any] | None, section: str, key: str) -> Any:
    if not m:
        return None
    return (m.get(section) or {}).get(key)


def _readings(metrics: Mapping[str, Any]) -> dict[str, Mapping[str, Any]]:
    """Each reading's metrics; a metrics dict without ``readings`` is one unnamed reading."""
    by = metrics.get("readings")
    if by:
        return dict(by)
    return {"corrected": metrics}


def _run_state(m: Mapping[str, Any] | None) -> str:
    """'ok', or how the run ended (e.g. 'fell at 1.24 s')."""
    if not m:
        return "not run"
    if m.get("status") == "ok":
        return "ok"
    return f"{m.get('status')} ({m.get('message', '')})".replace(" ()", "")


def claim_reasons(
    runs: Mapping[str, Mapping[str, Any]],
    fault: Mapping[str, Any],
    allocator: str,
    vf_fasa: str = "vf-fasa",
    fault_runs: Mapping[str, Mapping[str, Any]] | None = None,
) -> dict[str, str]:
    """For each claim, the numbers it was judged on, as a sentence a reader can check.

    Args:
        runs: Metrics by "controller/allocator/noise".
        fault: Fault reductions by "scenario/allocator" (or "scenario/variant/allocator").
        allocator: "pinv" or "qp".
        vf_fasa: Key of the VF-FASA runs (the paper's diagonal model, or FULL_M).
        fault_runs: The fault runs' own metrics by key, to say why a weighted run fell.
    """

    def m(ctrl: str) -> Mapping[str, Any]:
        key = vf_fasa if ctrl == "vf-fasa" else ctrl
        return runs.get(f"{key}/{allocator}/low", {})

    def val(ctrl: str, section: str, key: str, unit: str, digits: int = 3) -> str:
        mm = m(ctrl)
        if not mm:
            return f"{LABELS[ctrl]} not run"
        if mm.get("status") != "ok":
            return f"{LABELS[ctrl]} {_run_state(mm)}"
        x = _metric(mm, section, key)
        return f"{LABELS[ctrl]} {'never' if x is None else _fmt(x, digits) + ' ' + unit}"

    out: dict[str, str] = {}
    out["faster_standing_than_mfpd_and_vfmpc"] = "rise time: " + ", ".join(
        val(c, "standing", "rise_time_s", "s") for c in ("vf-fasa", "mf-pd", "vf-mpc")
    )
    out["smaller_push_deviation_than_pds"] = "peak p_y: " + ", ".join(
        val(c, "push", "peak_py_mm", "mm") for c in ("vf-fasa", "mf-pd", "dc-pd")
    )
    parts = []
    for c in ("vf-fasa", "mf-pd", "dc-pd"):
        mm = m(c)
        rm = _metric(mm, "tracking", "rmse") if mm.get("status") == "ok" else None
        if rm:
            parts.append(
                f"{LABELS[c]} {_fmt(rm.get('roll_deg'))}/{_fmt(rm.get('pitch_deg'))}/"
                f"{_fmt(rm.get('yaw_deg'))}°"
            )
        else:
            parts.append(f"{LABELS[c]} {_run_state(mm) if mm else 'not run'}")
    out["lower_attitude_rmse_than_pds"] = "roll/pitch/yaw RMSE: " + ", ".join(parts)
    prefix = "" if vf_fasa == "vf-fasa" else f"{vf_fasa}/"
    for claim, sc, key, nom, wtd in (
        (
            "rf_unloading_ge_95pct",
            "fault-leg",
            "rf_fz_reduction_pct",
            "rf_fz_nominal_n",
            "rf_fz_weighted_n",
        ),
        (
            "torso_torque_reduction",
            "fault-torso",
            "tau_f1_peak_reduction_pct",
            "tau_f1_peak_nominal_nm",
            "tau_f1_peak_weighted_nm",
        ),
    ):
        red = fault.get(f"{sc}/{prefix}{allocator}", {})
        if not red:
            out[claim] = "not run"
        elif red.get("nominal_status") != "ok":
            out[claim] = f"the W = I run {red.get('nominal_status')}"
        elif red.get("status") != "ok":
            out[claim] = f"the weighted run {red.get('status')}"
            wm = (fault_runs or {}).get(f"{sc}/{vf_fasa}/{allocator}/low") or {}
            pull = ((wm.get("extras") or {}).get("commanded_min_fz_n") or {}).get("rf")
            if claim == "rf_unloading_ge_95pct" and pull is not None and pull < 0.0:
                out[claim] += (
                    f": the allocation commanded the right-front foot down to f_z = {pull:.3g} N,"
                    " i.e. to pull, which a foot cannot"
                )
        else:
            unit = "N" if "fz" in key else "N·m"
            out[claim] = (
                f"{_fmt(red.get(nom))} → {_fmt(red.get(wtd))} {unit} ({_fmt(red.get(key))} %)"
            )
    return out


def _verdict(metrics: Mapping[str, Any]) -> list[str]:
    """One paragraph per reading: how many claims hold in the paper's setting, and why not."""
    lines: list[str] = []
    for reading, rm in _readings(metrics).items():
        claims = rm.get("claims") or {}
        if not claims:
            continue
        held = [k for k, v in claims.items() if v]
        reasons = claim_reasons(
            rm["runs"], rm["fault"].get("runs", {}), "pinv", fault_runs=rm.get("fault_runs")
        )
        other = []
        for key, label in (
            ("claims_qp", "with the QP"),
            ("claims_full_m", "with the full M"),
            ("claims_full_m_qp", "with the QP and the full M"),
        ):
            c = rm.get(key) or {}
            if c:
                other.append(f"{sum(1 for v in c.values() if v)}/{len(c)} {label}")
        lines.append(
            f"- **{reading.capitalize()} reading** (robot `{rm.get('robot', '')}`): "
            f"{len(held)}/{len(claims)} of the paper's claims hold in the paper's setting "
            f"(pseudoinverse, diagonal model, low noise)"
            + (f"; {', '.join(other)}" if other else "")
            + ". In the paper's setting: "
            + "; ".join(
                f"`{k}` {'holds' if v else 'fails'} ({reasons.get(k, '')})"
                for k, v in claims.items()
            )
            + "."
        )
    lines += _why_readings_differ(metrics)
    return lines


def _why_readings_differ(metrics: Mapping[str, Any]) -> list[str]:
    """The mechanism, with its numbers, when both readings were run."""
    readings = _readings(metrics)
    coupling = metrics.get("model_coupling") or {}
    if not {"corrected", "published"} <= set(readings) or not coupling:
        return []

    def vf(reading: str, a: str) -> Mapping[str, Any]:
        return readings[reading]["runs"].get(f"vf-fasa/{a}/low") or {}

    def relaxed(reading: str) -> str:
        rel = (vf(reading, "qp").get("extras") or {}).get("relaxed_pct") or {}
        return "/".join(_fmt(rel.get(p)) for p in ("standing", "push", "tracking"))

    def forces(reading: str) -> str:
        m = vf(reading, "pinv")
        pf = (m.get("extras") or {}).get("push_forces") or {}
        if m.get("status") != "ok" or not pf:
            return _run_state(m)
        return (
            f"rides out the push with the left-front f_z rising to {_fmt(pf.get('lf_fz_max_n'))} N"
            f" and the right-front dropping to {_fmt(pf.get('rf_fz_min_n'))} N (paper:"
            f" ≈ {PAPER_PUSH_FORCES['lf_fz_max_n']:.0f} and"
            f" ≈ {PAPER_PUSH_FORCES['rf_fz_min_n']:.0f} N)"
        )

    gain = {r: coupling.get(f"{r}/base-origin", {}).get("min_gain_ratio") for r in readings}
    full = {
        r: sum(1 for v in (readings[r].get("claims_full_m") or {}).values() if v) for r in readings
    }
    text = (
        "- **Why the readings differ.** They differ in one number, b_f1's I_zz, which adds"
        " 1.16 kg m² to M[yaw, yaw], M[q_f1, q_f1] and their coupling; the paper's diagonal"
        " model drops that coupling. Along its worst direction the diagonal model over-estimates"
        f" the inertia {_fmt(1.0 / gain['published'] if gain['published'] else None)}× printed"
        f" and {_fmt(1.0 / gain['corrected'] if gain['corrected'] else None)}× corrected, and"
        " VF-FASA's gains there are multiplied by as much. In the paper's setting (pseudoinverse,"
        f" diagonal model), VF-FASA {forces('corrected')} under the corrected reading; under the"
        f" printed one it {forces('published')}. With the QP, its demand is outside the friction"
        f" cones on {relaxed('corrected')} % of the stand-up/push/tracking ticks corrected and"
        f" {relaxed('published')} % printed."
    )
    if readings["corrected"].get("claims_full_m") and readings["published"].get("claims_full_m"):
        text += (
            f" With the full M the two readings give {full['corrected']}/5 and"
            f" {full['published']}/5 in the pseudoinverse setting: the reading matters through"
            " the diagonal model."
        )
    return [text]


def render_report(metrics: Mapping[str, Any]) -> str:
    """The Markdown report: paper and ours side by side under each reading, the claims, why."""
    readings = _readings(metrics)
    primary = next(iter(readings))
    lines = [
        "# VF-FASA reproduction report",
        "",
        "Robot: the paper's three-link crocodile (Table II). Scenario:"
        " stand 0 → 200 mm at t = 0, 100 N push in +y on the base link's CoM over 1.0–1.5 s,"
        " sine tracking of all eight states over 2–4 s (choices stated in"
        " `vffasa.sim.scenarios`). Plant: Pinocchio ABA at 0.002 s, point feet that cannot pull"
        " and slip outside the true friction cone (μ = 0.5). Our plant is not the paper's, so our"
        " numbers differ; each table shows the paper's value beside ours.",
        "",
        "Table II's front link prints I_zz = 1288.45e-3 kg m², which no rigid body has (it"
        " exceeds I_xx + I_yy = 161.84e-3). vffasa reads it as a ×10 misprint, 128.845e-3, chosen"
        " on physical validity and the foot forces of section V.A before the claims were judged"
        " (evidence in `urdf/README.md`). Readings in this report:",
        "",
        *(f"- {READING_TEXT.get(r, r)}" for r in readings),
        "",
        "`pinv` is the paper's allocation (eq. 38, no limits enforced); `qp` is eq. (31) as stated"
        " (friction cones, 1 N ≤ f_n ≤ 300 N, |τ| ≤ 100 N·m) on ProxSuite.",
        "",
    ]
    if metrics.get("quick"):
        lines += ["**Quick run** (VF-FASA and MF-PD, low noise only).", ""]
    lines += ["## Verdict", "", *_verdict(metrics), ""]

    def row(cells: list[str]) -> str:
        return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

    for noise in NOISES:
        if not any(k.endswith(f"/{noise}") for rm in readings.values() for k in rm["runs"]):
            continue
        lines += [
            f"## Standing and push ({noise} noise)",
            "",
            row(
                [
                    "reading",
                    "controller",
                    "allocator",
                    "status",
                    "rise time [s] paper / ours",
                    "final p_z [mm] paper / ours",
                    "peak p_y [mm] paper / ours",
                    "p_y recovery [s] paper / ours",
                    "roll overshoot [°] paper / ours",
                    "roll recovery [s] paper / ours",
                ]
            ),
            row(["---"] * 10),
        ]
        for reading, c, a, m in _table_runs(readings, noise):
            p = PAPER if noise == "low" else {}
            rise = _metric(m, "standing", "rise_time_s")
            settle = _metric(m, "standing", "settling_time_s")
            rise_txt = _fmt(rise) if rise is not None else f"never (settles {_fmt(settle)})"
            paper_rise = p.get("rise_time_s", {}).get(c) if p and c != FULL_M else None
            paper_rise_txt = _fmt(paper_rise)
            if p and paper_rise is None and p["settling_time_s"].get(c) is not None and c != FULL_M:
                paper_rise_txt = f"never (settles {_fmt(p['settling_time_s'][c])})"
            cells = [
                reading,
                LABELS[c],
                a,
                str(m.get("status")),
                f"{paper_rise_txt} / {rise_txt}",
            ]
            for key, section, pk in (
                ("final_pz_mm", "standing", "final_pz_mm"),
                ("peak_py_mm", "push", "peak_py_mm"),
                ("recovery_s", "push", "recovery_s"),
                ("roll_overshoot_deg", "push", "roll_overshoot_deg"),
                ("roll_recovery_s", "push", "roll_recovery_s"),
            ):
                pv = p.get(pk, {}).get(c) if p and c != FULL_M else None
                cells.append(f"{_fmt(pv)} / {_fmt(_metric(m, section, key))}")
            lines.append(row(cells))
        lines.append("")
        lines += [
            f"## Tracking RMSE over 2–4 s ({noise} noise)",
            "",
            "The paper shows these only as a radar chart (Fig. 5); ours are in `fig5_rmse_*.png`.",
            "",
        ]
        names = ["roll_deg", "pitch_deg", "yaw_deg", "px_mm", "py_mm", "pz_mm"]
        names += ["q_f1_deg", "q_h1_deg"]
        lines += [
            row(["reading", "controller", "allocator", *names]),
            row(["---"] * (3 + len(names))),
        ]
        for reading, c, a, m in _table_runs(readings, noise):
            rmse_ = _metric(m, "tracking", "rmse") or {}
            lines.append(row([reading, LABELS[c], a, *(_fmt(rmse_.get(k)) for k in names)]))
        lines.append("")

    lines += _reading_section(metrics, readings, row)

    lines += [
        "## Fault tolerance (section V.C, VF-FASA, low noise)",
        "",
        "The paper's controller model (diagonal M) and the full M, under each reading, and"
        " (first reading) the paper's model with the momentum observer (beyond the paper)."
        " Two definitions side by side (`vffasa.metrics`, `docs/reproduction-notes.md`): *ours*"
        " (steady state: the right-front f_z averaged over 3.5–4 s, the peak |τ_f1| over 2–4 s,"
        " in both runs) and *the paper's reading* (its 175 N of a 202-N robot is no standing load"
        " share: the W = I value is the peak over the whole run — standing, push and tracking, as"
        " Fig. 7(a) shows them — and the weighted value the peak once the weights have reached"
        " 100, 2.5–4 s). The paper's column gives its one number per quantity on both.",
        "",
    ]
    cols = [
        (r, a, v)
        for r in readings
        for v in ("", FULL_M, OBSERVER)
        for a in ALLOCATORS
        if not v
        or any(k.startswith(f"fault-leg/{v}/") for k in readings[r]["fault"].get("runs", {}))
    ]
    variant_label = {"": "", FULL_M: ", full M", OBSERVER: ", + observer"}
    lines += [
        row(
            [
                "quantity",
                "paper",
                *(f"{r}: {a}{variant_label[v]}" for r, a, v in cols),
            ]
        ),
        row(["---"] * (2 + len(cols))),
    ]
    for key, label, src in (
        ("rf_fz_nominal_n", "ours: right-front f_z at W = I [N] (3.5–4 s mean)", "fault-leg"),
        ("rf_fz_weighted_n", "ours: right-front f_z, w_rf = 100 [N] (3.5–4 s mean)", "fault-leg"),
        ("rf_fz_reduction_pct", "ours: right-front f_z reduction [%]", "fault-leg"),
        (
            "rf_fz_peak_nominal_n",
            "paper's reading: peak f_z,rf at W = I, whole run [N]",
            "fault-leg",
        ),
        ("rf_fz_peak_nominal_t_s", "paper's reading: time of that peak [s]", "fault-leg"),
        (
            "rf_fz_peak_nominal_by_phase_n",
            "paper's reading: peak f_z,rf at W = I in each phase [N]",
            "fault-leg",
        ),
        (
            "rf_fz_peak_weighted_n",
            "paper's reading: peak f_z,rf, w_rf = 100, 2.5–4 s [N]",
            "fault-leg",
        ),
        ("rf_fz_peak_reduction_pct", "paper's reading: right-front f_z reduction [%]", "fault-leg"),
        ("tau_f1_peak_nominal_nm", "ours: peak |τ_f1| at W = I [N·m] (2–4 s)", "fault-torso"),
        (
            "tau_f1_peak_weighted_nm",
            "ours: peak |τ_f1|, w_torso = 100 [N·m] (2–4 s)",
            "fault-torso",
        ),
        ("tau_f1_peak_reduction_pct", "ours: peak |τ_f1| reduction [%]", "fault-torso"),
        (
            "tau_f1_run_peak_nominal_nm",
            "paper's reading: peak |τ_f1| at W = I, whole run [N·m]",
            "fault-torso",
        ),
        (
            "tau_f1_run_peak_weighted_nm",
            "paper's reading: peak |τ_f1|, w_torso = 100, 2.5–4 s [N·m]",
            "fault-torso",
        ),
        (
            "tau_f1_run_peak_reduction_pct",
            "paper's reading: peak |τ_f1| reduction [%]",
            "fault-torso",
        ),
    ):
        paper_key = {
            "rf_fz_peak_nominal_n": "rf_fz_nominal_n",
            "rf_fz_peak_weighted_n": "rf_fz_weighted_n",
            "rf_fz_peak_reduction_pct": "rf_fz_reduction_pct",
            "tau_f1_run_peak_nominal_nm": "tau_f1_peak_nominal_nm",
            "tau_f1_run_peak_weighted_nm": "tau_f1_peak_weighted_nm",
            "tau_f1_run_peak_reduction_pct": "tau_f1_peak_reduction_pct",
        }.get(key, key)
        cells = [label, _fmt(PAPER_FAULT.get(paper_key))]
        for r, a, v in cols:
            fr = readings[r]["fault"].get("runs", {})
            cells.append(_fmt(fr.get(f"{src}/{v + '/' if v else ''}{a}", {}).get(key)))
        lines.append(row(cells))
    lines.append("")

    timing = metrics.get("timing", {})
    lines += [
        "## Computation time (Table III)",
        "",
        "Full control step (measured state in → foot forces and torso torques out) over the 4-s "
        f"`paper` scenario (low noise, {primary} reading) after 10 warm-up steps, run serially "
        "after every other run of the job has finished, so that no run of the job computes "
        "beside it (the machine's other load still can; compare the controllers with each other, "
        "not across machines). "
        "The paper's figures are MATLAB on an i7-9700.",
        "",
        row(
            [
                "controller",
                "paper mean [ms]",
                "ours pinv mean [ms]",
                "ours qp mean [ms]",
                "ours qp p99 [ms]",
                "paper ≤ 4 ms [%]",
                "ours qp ≤ 4 ms [%]",
                "ours qp ≤ 1 ms [%]",
            ]
        ),
        row(["---"] * 8),
    ]
    for c in CONTROLLERS:
        tp = timing.get(f"{c}/pinv", {})
        tq = timing.get(f"{c}/qp", {})
        if not tq and not tp:
            continue
        lines.append(
            row(
                [
                    LABELS[c],
                    _fmt(PAPER["step_mean_ms"][c], 4),
                    _fmt(tp.get("mean_us", math.nan) / 1e3),
                    _fmt(tq.get("mean_us", math.nan) / 1e3),
                    _fmt(tq.get("p99_us", math.nan) / 1e3),
                    _fmt(PAPER["within_4ms_pct"][c]),
                    _fmt(tq.get("within_4ms_pct")),
                    _fmt(tq.get("within_1ms_pct")),
                ]
            )
        )
    lines.append("")

    crawl = metrics.get("crawl") or {}
    if crawl:
        lines += [
            "## Crawl (section V.C, Fig. 7(e))",
            "",
            f"VF-FASA with the QP, flat ground, μ = 0.5, low noise, {crawl.get('cycles')} cycles of"
            " the 2.4-s, 0.22-m crawl with weight-scheduled load transfer (`fig7e_crawl.png`: the"
            " right legs' vertical forces through standing, transition and crawling). The paper"
            " shows this only as a figure.",
            "",
            row(["quantity", "ours"]),
            row(["---"] * 2),
            *(
                row([k, _fmt(v)])
                for k, v in crawl.items()
                if k not in ("figure", "controller", "allocator")
                and isinstance(v, (int, float, str, bool))
            ),
            "",
        ]
    settings = [("claims", "pinv (paper)"), ("claims_qp", "qp")]
    settings += [("claims_full_m", "pinv, full M"), ("claims_full_m_qp", "qp, full M")]
    ccols = [(r, k, label) for r in readings for k, label in settings]
    lines += [
        "## The paper's claims",
        "",
        "Judged at low noise. The paper's setting is the pseudoinverse with the diagonal"
        " controller model; the other columns judge VF-FASA with the QP and/or the full M. The"
        " numbers each verdict rests on are in the Verdict section above.",
        "",
        row(["claim", "criterion", *(f"{r}: {label}" for r, _, label in ccols)]),
        row(["---"] * (2 + len(ccols))),
    ]
    for key, text in CLAIMS.items():
        lines.append(
            row(
                [
                    key,
                    text,
                    *(_fmt((readings[r].get(k) or {}).get(key)) for r, k, _ in ccols),
                ]
            )
        )
    lines.append("")
    failed = []
    for reading, rm in readings.items():
        failed += [
            f"{reading}: `{k}` ({_run_state(m)})"
            for k, m in rm["runs"].items()
            if m.get("status") != "ok"
        ]
        for k, red in (rm.get("fault", {}).get("runs") or {}).items():
            if red.get("nominal_status") != "ok":
                failed.append(f"{reading}: `{k}`: the W = I run {red.get('nominal_status')}")
            elif red.get("status") != "ok":
                failed.append(f"{reading}: `{k}`: the weighted run {red.get('status')}")
    if failed:
        lines += [
            "## Runs that did not finish",
            "",
            "A run that falls or fails stops cleanly; its metrics up to then are in"
            " `metrics.json`.",
            "",
            *(f"- {f}" for f in failed),
            "",
        ]
    lines += [
        "## Settings",
        "",
        f"- controller model: {metrics['settings']['controller_model']}",
        f"- velocity: {metrics['settings']['velocity_source']}",
        f"- friction: {metrics['settings'].get('friction', '')}",
        "- noise (section IV): measurement noise on base position (10 mm), attitude (1°), torso "
        "angles (0.1°) and foot positions (5 mm); actuation noise on foot forces (2 N) and torso "
        "torques (1 N·m); low = 0.1×, high = 1× (`vffasa.sim.noise`)",
        "- runs: the whole grid on the first reading; on the second, the runs the claims are"
        " judged on (low noise) — see `vffasa.reproduce`",
        f"- seed {metrics['seed']}; wall time {metrics.get('wall_time_s', 0):.1f} s",
        "",
    ]
    return "\n".join(lines)


def _reading_section(
    metrics: Mapping[str, Any],
    readings: Mapping[str, Mapping[str, Any]],
    row: Callable[[list[str]], str],
) -> list[str]:
    """Relaxed share per phase, push foot forces against section V.A, and the model coupling."""
    lines = [
        "## The two readings: allocation, foot forces, model (low noise)",
        "",
        "Relaxed share: control ticks [%] on which the QP could not meet the virtual force inside"
        " the friction cones and limits (the pseudoinverse enforces none, so it has no such"
        " ticks). Foot forces: the plant's vertical forces under the push; section V.A gives"
        f" left front ~{PAPER_PUSH_FORCES['lf_fz_max_n']:.0f} N and right front"
        f" ~{PAPER_PUSH_FORCES['rf_fz_min_n']:.0f} N. Virtual force: the largest |f̂_y| and"
        " |τ̂_f1| in the push phase (Fig. 6).",
        "",
        row(
            [
                "reading",
                "controller",
                "allocator",
                "status",
                "relaxed stand-up [%]",
                "relaxed push [%]",
                "relaxed tracking [%]",
                "lf f_z max [N] paper / ours",
                "rf f_z min [N] paper / ours",
                "peak |f̂_y| [N]",
                "peak |τ̂_f1| [N·m]",
            ]
        ),
        row(["---"] * 11),
    ]
    for reading, c, a, m in _table_runs(readings, "low"):
        ex = m.get("extras") or {}
        rel = ex.get("relaxed_pct") or {}
        pf = ex.get("push_forces") or {}
        vf = (ex.get("virtual_forces") or {}).get("push") or {}
        lines.append(
            row(
                [
                    reading,
                    LABELS[c],
                    a,
                    _run_state(m),
                    _fmt(rel.get("standing")),
                    _fmt(rel.get("push")),
                    _fmt(rel.get("tracking")),
                    f"{_fmt(PAPER_PUSH_FORCES['lf_fz_max_n'])} / {_fmt(pf.get('lf_fz_max_n'))}",
                    f"{_fmt(PAPER_PUSH_FORCES['rf_fz_min_n'])} / {_fmt(pf.get('rf_fz_min_n'))}",
                    _fmt(vf.get("fy_peak_n")),
                    _fmt(vf.get("tau_f1_peak_nm")),
                ]
            )
        )
    lines.append("")
    coupling = metrics.get("model_coupling") or {}
    if coupling:
        lines += [
            "The diagonal model against the full M at the standing pose, in the paper's"
            " coordinates with the base velocity taken at the base frame's origin (vffasa's"
            " controllers) or at link b's CoM (where eq. 4 writes the wrench). The smallest"
            " eigenvalue of D^-½ M D^-½ is how much lighter than the model the robot is along its"
            " worst direction; the controller's gains there are multiplied by its inverse.",
            "",
            row(
                [
                    "reading / base point",
                    "D yaw [kg m²]",
                    "D q_f1 [kg m²]",
                    "worst coupling |M_ij|/√(M_ii M_jj)",
                    "min eig D^-½ M D^-½",
                ]
            ),
            row(["---"] * 5),
        ]
        for key, c in coupling.items():
            d = c["diagonal"]
            lines.append(
                row(
                    [
                        key,
                        f"{d[2]:.4f}",
                        f"{d[6]:.4f}" if len(d) > 6 else "—",
                        f"{c['worst_coupling']:.3f} ({c['worst_pair'][0]}–{c['worst_pair'][1]})",
                        f"{c['min_gain_ratio']:.3f}",
                    ]
                )
            )
        lines.append("")
    return lines


_SECTION_NAMES = {
    "main": "main grid (both Table II readings) and fault runs",
    "plant": "rigid plant vs MuJoCo on `crocodile-full`",
    "crawl": "crawl (Fig. 7(e))",
    "claim": "claim map (rigid plant and MuJoCo row)",
    "figure": "figures (Fig. 4–7 analogues)",
}


def _table_runs(
    readings: Mapping[str, Mapping[str, Any]], noise: str
) -> Iterator[tuple[str, str, str, Mapping[str, Any]]]:
    """Every report row's run at ``noise``: (reading, controller, allocator, metrics).

    In table order (readings, then :data:`REPORT_ROWS`, then allocators); runs not made are left
    out.
    """
    for reading, rm in readings.items():
        for c in REPORT_ROWS:
            for a in ALLOCATORS:
                m = rm["runs"].get(f"{c}/{a}/{noise}")
                if m is not None:
                    yield reading, c, a, m


def render_schedule(schedule: Mapping[str, Any]) -> str:
    """The job's cost: runs per section, those shared with an earlier section, CPU time."""
    sections = schedule.get("sections") or {}
    tp = schedule.get("timing_pass") or {}
    lines = [
        "## How long this took",
        "",
        f"One pool of {schedule.get('workers')} worker process(es) ran every section's runs, the"
        " most expensive first (a VF-MPC run costs about two rigid VF-FASA runs, a MuJoCo run"
        " about four); a run"
        " two sections ask for ran once and serves both (the claim map's paper-setting cells are"
        " the main grid's runs, its MuJoCo μ = 0.5 cell the plant comparison's). "
        + (
            "The claim map's rigid-plant runs that share a prefix (the pushes until 1.0 s, the"
            " paper and fault runs until 2.0 s) ran as branched simulations, each shared prefix"
            " once (`vffasa.sim.branch`; every run bit-identical to its run alone): "
            f"{int(schedule.get('jobs', 0))} jobs. "
            if schedule.get("runs", schedule.get("jobs")) != schedule.get("jobs")
            else ""
        )
        + f"{int(schedule.get('runs', schedule.get('jobs', 0)))} runs in"
        f" {_fmt(schedule.get('wall_s'))} s of wall time,"
        f" {_fmt(schedule.get('cpu_s'))} s of CPU in the workers; the workers were running a job"
        f" {100 * float(schedule.get('busy_fraction', 0.0)):.0f} % of that time, and the last"
        f" {_fmt(schedule.get('tail_s'))} s had a worker with nothing left to start. The whole"
        f" job took {_fmt(schedule.get('total_wall_s'))} s: before the pool, the Table III timing"
        f" pass ({int(tp.get('runs', 0))} runs, serial, alone, which are the main grid's own:"
        f" {_fmt(tp.get('wall_s'))} s); after it, the claim-map figure and the report in this"
        " process.",
        "",
        "| section | runs asked for | run by this section | shared with an earlier one | CPU [s] |",
        "| --- | --- | --- | --- | --- |",
    ]
    for key, name in _SECTION_NAMES.items():
        sec = sections.get(key)
        if not sec:
            continue
        lines.append(
            f"| {name} | {sec['runs']} | {sec['executed']} | "
            f"{sec['shared_from_earlier_sections']} | {_fmt(sec['cpu_s'])} |"
        )
    return "\n".join(lines) + "\n"

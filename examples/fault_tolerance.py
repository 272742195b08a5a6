"""Unload the right-front leg and the torso by raising their allocation weights (section V.C)."""

import argparse

from vffasa.experiment import RunSpec, execute
from vffasa.metrics import fault_reduction


def main(duration: float = 4.0) -> dict:
    """Run the three fault scenarios and return the reductions."""
    metrics = {}
    for scenario in ("fault-nominal", "fault-leg", "fault-torso"):
        spec = RunSpec("vf-fasa", "qp", scenario, "low", seed=0, duration=duration)
        run, metrics[scenario] = execute(spec)
        print(f"{scenario:>13}: {run.status}")
    leg = fault_reduction(metrics["fault-leg"], metrics["fault-nominal"])
    torso = fault_reduction(metrics["fault-torso"], metrics["fault-nominal"])
    if "rf_fz_reduction_pct" in leg:
        print(
            f"right-front f_z {leg['rf_fz_nominal_n']:.1f} N -> {leg['rf_fz_weighted_n']:.2f} N "
            f"({leg['rf_fz_reduction_pct']:.1f} % less; paper 98.6 %)"
        )
    if "tau_f1_peak_reduction_pct" in torso:
        print(
            f"peak |tau_f1| {torso['tau_f1_peak_nominal_nm']:.1f} -> "
            f"{torso['tau_f1_peak_weighted_nm']:.1f} N m "
            f"({torso['tau_f1_peak_reduction_pct']:.1f} % less; paper 62 %)"
        )
    return {"leg": leg, "torso": torso}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=4.0, help="simulated time [s]")
    main(parser.parse_args().duration)

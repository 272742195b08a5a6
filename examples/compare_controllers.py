"""Run VF-FASA, MF-PD, DC-PD and VF-MPC (ours and the paper's) on the 4-s scenario, one table."""

import argparse

from vffasa.experiment import RunSpec, execute


def main(duration: float = 4.0) -> dict:
    """Run the four controllers, and VF-MPC as the paper states it, and return their metrics.

    ``vf-mpc`` has a Riccati terminal cost; ``vf-mpc-paper`` is the paper's statement of it (its
    8-step horizon, no terminal cost), which stands up slowly.
    """
    rows = {}
    header = ("controller", "status", "rise [s]", "peak p_y [mm]", "roll RMSE [deg]")
    print(f"{header[0]:<12} {header[1]:<7} {header[2]:>9} {header[3]:>14} {header[4]:>16}")
    for controller in ("vf-fasa", "mf-pd", "dc-pd", "vf-mpc", "vf-mpc-paper"):
        spec = RunSpec(controller, "qp", "paper", "low", seed=0, duration=duration)
        run, m = execute(spec)
        rows[controller] = m
        rise = (m.get("standing") or {}).get("rise_time_s")
        peak = (m.get("push") or {}).get("peak_py_mm")
        roll = ((m.get("tracking") or {}).get("rmse") or {}).get("roll_deg")

        def f(x, fmt):
            return format(x, fmt) if isinstance(x, float) else "—"

        print(
            f"{controller:<12} {run.status:<7} {f(rise, '9.3f'):>9} {f(peak, '14.1f'):>14} "
            f"{f(roll, '16.3f'):>16}"
        )
    return rows


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=4.0, help="simulated time [s]")
    main(parser.parse_args().duration)

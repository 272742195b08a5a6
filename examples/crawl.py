"""Crawl the crocodile across flat, rugged and sloped ground by scheduling each leg's weights."""

import argparse

from vffasa.experiment import RunSpec, execute


def main(duration: float | None = None) -> dict:
    """Crawl on three terrains and return their crawl metrics."""
    out = {}
    for terrain, slope in (("flat", 0.0), ("rugged", 0.0), ("slope", 20.0)):
        spec = RunSpec(
            "vf-fasa",
            "qp",
            "crawl",
            "low",
            terrain=terrain,
            slope_deg=slope,
            cycles=1,
            mu=0.5,
            duration=duration,
        )
        run, metrics = execute(spec)
        crawl = metrics.get("crawl", {})
        out[terrain] = crawl
        walked = crawl.get("distance_mm")
        print(
            f"{terrain:>6}: {run.status}, walked {walked if walked is None else round(walked)} of "
            f"{crawl.get('distance_commanded_mm')} mm, min margin {crawl.get('min_margin_mm')} mm"
        )
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=None, help="cut the run short [s]")
    main(parser.parse_args().duration)

"""Leave-one-out check of the interpolated systematic terms of an error model.

Each calibrated point of the reference's own term (against a converged model) and of
the finite-size term is predicted from the others (:mod:`wetgran.target.interpolation`)
and compared with its measured term; prints the Markdown tables of
``docs/validation/interpolation.md``::

    python benchmarks/bench_interpolation.py [--error-model FILE]
"""

from __future__ import annotations

import argparse
import math

from wetgran.target import load_error_model
from wetgran.target.interpolation import TermSurface


def main() -> None:
    """Print one table per term, and how many held-out terms lie within 1, 2, 3 sigma."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--error-model", default=None, help="default: the shipped one")
    em = load_error_model(parser.parse_args().error_model)
    sets = {"the reference against a converged model": em.reference["converged"]["points"],
            "finite size": em.finite_size}
    for name, entries in sets.items():
        surface = TermSurface.fit([(e.phi, e.eps) for e in entries],
                                  [e.combined for e in entries])
        if surface is None:
            print(f"{name}: too few points to interpolate\n")
            continue
        print(f"**{name}** ({len(surface.points)} points; length scales u "
              f"{surface.length_u:.2f}, w {surface.length_w:.2f}; nugget "
              f"{surface.nugget:.2f} of the variance {surface.amplitude:.2f} of ln term)\n")
        print("| phi | eps | measured term | predicted without it | x/ (1 sigma) | z |\n"
              "| --- | --- | --- | --- | --- | --- |")
        loo = surface.leave_one_out()
        for p in loo:
            print(f"| {p.phi:g} | {p.eps:g} | {100 * p.measured:.2f} % | "
                  f"{100 * p.prediction.term:.2f} % | {math.exp(p.prediction.total):.2f} | "
                  f"{p.z:+.2f} |")
        z = [abs(p.z) for p in loo]
        print(f"\nwithin 1 sigma {sum(x <= 1 for x in z)}/{len(z)}, 2 sigma "
              f"{sum(x <= 2 for x in z)}/{len(z)}, 3 sigma {sum(x <= 3 for x in z)}/{len(z)}; "
              f"largest |z| {max(z):.2f}\n")


if __name__ == "__main__":
    main()

"""What a reference lead does for each law: the training cases' scores with and without one.

The controller's ``reference_lead`` gives the law x_d at the sample's stamp plus the lead, to
make up for the loop's delay. This scores both laws at their default gains on the tuner's
training cases (:mod:`dea_controller.experiments.tuning`: sines at 0.5, 1 and 4 Hz, in lockstep
and replaying the two measured latency profiles) for several leads, and prints e_rms and the
score (the share of the open loop's error left) per condition, and the worst score; each
law's worst score with a lead is written (``bench/results/``) beside its score without one.

Usage: ``python bench/reference_lead.py``.
"""

from __future__ import annotations

import argparse

from bench_results import Figure, Floor, write_results
from dea_controller.experiments.tuning_cases import training_cases
from dea_controller.experiments.tuning_cost import case_score
from dea_controller.experiments.tuning_search import default_gains
from dea_interfaces.blas_threads import limit_blas_threads

LEADS = (0.0, 0.25e-3, 0.5e-3, 1.0e-3, 2.0e-3)  # s


def main() -> None:
    """Print, per law and lead, the worst score per condition and over all training cases."""
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    limit_blas_threads()
    cases = training_cases()
    conditions = sorted({c.condition for c in cases})
    print("worst score (share of the open loop's error) per condition; lead in ms")
    print(f"{'law':<6} {'lead':>5}  " + "  ".join(f"{c:>18}" for c in conditions) + "   worst")
    figures = []
    table: dict[str, dict[str, dict[str, float]]] = {}
    for kind in ("pbsmc", "pid"):
        gains = default_gains(kind)
        table[kind] = {}
        for lead in LEADS:
            worst = {c: 0.0 for c in conditions}
            for case in cases:
                worst[case.condition] = max(
                    worst[case.condition], case_score(kind, gains, case, lead)
                )
            cells = "  ".join(f"{worst[c]:18.3f}" for c in conditions)
            print(f"{kind:<6} {lead * 1e3:5.2f}  {cells}   {max(worst.values()):.3f}", flush=True)
            table[kind][f"{lead:g}"] = worst
            without = Floor(f"{kind}, no lead: worst score", max(table[kind]["0"].values()), "1")
            figures.append(
                Figure(
                    f"{kind}, lead {lead * 1e3:.2f} ms: worst score",
                    max(worst.values()),
                    "1",
                    None if lead == 0.0 else without,
                )
            )
    write_results(
        "reference_lead",
        figures,
        details={"worst_score_per_condition": table},
        note="A score is the share of the open loop's error left (lower is better).",
    )


if __name__ == "__main__":
    main()

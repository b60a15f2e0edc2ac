"""The score table ``tune_gains`` prints: per case and gain set, e_m / e_rms and the score."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from dea_controller.experiments.tuning_cases import Case
from dea_controller.experiments.tuning_cost import (
    FAILED,
    batch_case_errors,
    draw_statistic,
    gains_accepted,
    open_loop_errors,
    open_loop_share,
)


def score_table(
    kind: str,
    gain_sets: Mapping[str, Mapping[str, float]],
    cases: Sequence[Case],
    statistic: str = "worst",
) -> str:
    """Markdown: per case and gain set, e_m / e_rms and the score.

    e_m / e_rms in % (the first draw's); the score is the share of the open loop's error (the
    ``statistic`` of the draws': :func:`~.tuning_cost.draw_statistic`).
    """
    names = list(gain_sets)
    lines = [
        "| case | open loop | " + " | ".join(f"{n}: e_m / e_rms (score)" for n in names) + " |",
        "|---|---|" + "---|" * len(names),
    ]
    worst = dict.fromkeys(names, 0.0)
    built = [name for name in names if gains_accepted(kind, gain_sets[name])]
    for case in cases:
        reference = open_loop_errors(case)
        runs = [(case, seed) for seed in case.seeds]
        draws = batch_case_errors(kind, [gain_sets[n] for n in built], runs) if built else []
        cells = []
        for name in names:
            if name not in built:
                cells.append("refused")
                worst[name] = FAILED
                continue
            errors = [run[built.index(name)] for run in draws]
            first = errors[0]
            if first is None or any(e is None for e in errors):
                cells.append("fails")
                worst[name] = FAILED
                continue
            score = draw_statistic([open_loop_share(e, reference) for e in errors], statistic)
            worst[name] = max(worst[name], score)
            cells.append(
                f"{first.max_error_percent:.2f} / {first.rms_error_percent:.2f} ({score:.3f})"
            )
        lines.append(
            f"| {case.name} | {reference.max_error_percent:.2f} / "
            f"{reference.rms_error_percent:.2f} | " + " | ".join(cells) + " |"
        )
    lines.append("| worst score | | " + " | ".join(f"{worst[n]:.3f}" for n in names) + " |")
    return "\n".join(lines) + "\n"

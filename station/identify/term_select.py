r"""`--terms auto`: keep a term family only when the data support it.

Forward selection on a score S of each model (the log evidence ln E of the MAP fit with
its prior scale chosen by the data, `station.identify.prior_scale`; without a prior
-BIC / 2 = -(N ln(RSS / N) + k ln N) / 2, Schwarz 1978, on the same scale): from the
geometric model, try adding each remaining family, take the one with the highest S, and
keep it when it raises S by more than THRESHOLD; stop when none does.

ln E - ln E' = ln B is the log Bayes factor of the two models. THRESHOLD = 3 is "strong"
evidence on the scale of Kass & Raftery ("Bayes factors", JASA 1995: 2 ln B > 6). A
family's scale factor is itself fitted (type-II), so a family the data do not need
shrinks towards zero and ties with the model without it (ln B ~ 0, a chi-square of one
degree of freedom over 2 in noise: ln B > 3 by chance in about 1.4 % of tries): the
threshold, not the shrinkage, keeps an unneeded family out. A family that is not
identifiable apart from the geometry (backlash with every pose approached from the same
side, whose columns are those of the joint zeros) cannot raise ln E either.

The comparison is reported in full (CAL.json `terms.selection.comparison`: every model
tried, its score and its gain over the model it extended).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

THRESHOLD = 3.0


def forward_selection(candidates: tuple[str, ...], base: tuple[float, Any],
                      fit_of: Callable[[tuple[str, ...], Any], tuple[float, Any] | None]
                      ) -> tuple[tuple[str, ...], list[dict], Any]:
    """(the families kept, the comparison table, the kept model's fit). `base` = (score,
    fit) of the model without families; fit_of(families, start_fit) -> (score, fit) fits a
    model from the fit of the model it extends, or None when it cannot be fitted (too few
    poses for its parameters: that model is listed with score None and never kept)."""
    chosen: tuple[str, ...] = ()
    best_score, best_fit = base
    table: list[dict] = [{"families": [], "score": best_score, "gain": 0.0, "kept": True}]
    remaining = list(candidates)
    while remaining:
        tried = []
        for family in remaining:
            families = tuple(f for f in candidates if f in (*chosen, family))
            answer = fit_of(families, best_fit)
            if answer is None:
                table.append({"families": list(families), "score": None, "gain": None,
                              "kept": False, "why": "too few poses for its parameters"})
                continue
            score, fit = answer
            tried.append((score, family, families, fit))
            table.append({"families": list(families), "score": score,
                          "gain": score - best_score, "kept": False})
        if not tried:
            break
        score, family, families, fit = max(tried, key=lambda row: row[0])
        if score - best_score <= THRESHOLD:
            break
        for row in table:
            if row["families"] == list(families):
                row["kept"] = True
        chosen, best_score, best_fit = families, score, fit
        remaining.remove(family)
    return chosen, table, best_fit

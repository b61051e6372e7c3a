"""What an identification found besides its parameters: the typed part of CAL.json.

`CalibrationReport` holds the entries `station.identify.record` writes beside the
parameters (settings, prior, outlier share and blocks, the robust fit, warnings, the
outliers kept, drift, adequacy, term families, and a flying collection's timing), each
None when a file from before it existed lacks it; `to_json` writes them as CAL.json has
them and `from_json` reads them back. Warnings are `Finding`s: their kind says what they
are about, so a front end picks them by kind, and their text is the one line CAL.json
stores. `RobustnessSummary` is the one reading of the robust fit's outcome that the
terminal report and the TUI both render.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import TypeVar

from station.model.choices import Loss, Prior

# A JSON document as json.loads gives it: CAL.json's entries are read and written as such.
JsonValue = None | bool | int | float | str | list["JsonValue"] | dict[str, "JsonValue"]
JsonDoc = dict[str, JsonValue]
Choice = TypeVar("Choice", bound=enum.StrEnum)

LARGE_OUTLIER_SHARE = 0.10  # above this share of flagged poses the fit warns


class FindingKind(enum.StrEnum):
    """What a warning is about."""

    MANY_OUTLIERS = "many outliers"  # more than LARGE_OUTLIER_SHARE of the poses flagged
    OUTLIER_BLOCKS = "outlier blocks"  # runs of consecutive outliers
    OUTLIERS_KEPT = "outliers kept"  # --keep-outliers: flagged poses stayed in the fit
    INADEQUATE = "inadequate"  # the residual is many times the measurement's noise
    PUSHED = "pushed"  # the data push a tolerance group's scale beyond its hyperprior
    OTHER = "other"  # a warning this station did not write (an older or newer file)


@dataclass(frozen=True)
class Finding:
    """One warning of a calibration: its kind and its line."""

    kind: FindingKind
    text: str

    @classmethod
    def many_outliers(cls, share: float) -> Finding:
        return cls(FindingKind.MANY_OUTLIERS,
                   f"{share:.0%} of the poses are outliers (more than "
                   f"{LARGE_OUTLIER_SHARE:.0%}): check the set-up (hook, anchor, cable) "
                   "before trusting this calibration")

    @classmethod
    def outlier_blocks(cls, blocks: list[tuple[int, int]]) -> Finding:
        return cls(FindingKind.OUTLIER_BLOCKS,
                   f"{len(blocks)} block(s) of consecutive outliers (rows "
                   + ", ".join(f"{a}-{b}" for a, b in blocks)
                   + "): the set-up probably changed during the collection")

    @classmethod
    def pushed(cls, factors: dict[str, float]) -> Finding:
        """The data want these groups' tolerances scaled by these factors, beyond what
        the hyperprior allows (`station.identify.prior_scale`)."""
        wants = ", ".join(f"the {g} x{v:.3g} {'wider' if v > 1 else 'narrower'}"
                          for g, v in factors.items())
        return cls(FindingKind.PUSHED,
                   f"the data want {wants}: an error source the model lacks (the "
                   "calibration keeps the candidate the region-out cross-validation chose)")

    @classmethod
    def outliers_kept(cls, n_kept: int) -> Finding:
        return cls(FindingKind.OUTLIERS_KEPT,
                   f"{n_kept} outlier pose(s) kept in the fit (--keep-outliers)")


def _choice(kind: type[Choice], word: object) -> Choice | None:
    """The member of `kind` a recorded word names, or None."""
    try:
        return kind(word)
    except ValueError:
        return None


@dataclass
class CalibrationReport:
    """CAL.json's entries beside the parameters (module docstring); None: not recorded."""

    settings: JsonDoc | None = None  # station.identify.settings.settings_json
    prior: JsonDoc | None = None  # kind, length sigma and its source, gauge, scale
    outlier_share: float | None = None
    outlier_blocks: list[tuple[int, int]] | None = None  # (first, last) row of each run
    robust: JsonDoc | None = None  # the robust fit's settings (loss, ...)
    warnings: list[Finding] | None = None
    outliers_kept: list[int] | None = None  # --keep-outliers: the flagged rows kept
    drift: JsonDoc | None = None  # station.identify.drift.DriftFit.to_json
    adequacy: JsonDoc | None = None  # station.identify.adequacy.assess
    terms: JsonDoc | None = None  # families, inputs, selection, identifiability
    timing: JsonDoc | None = None  # a flying collection's clock offset and lag
    final: JsonDoc | None = None  # the final candidates and the one chosen (identify.candidates)

    @property
    def loss(self) -> Loss | None:
        """The loss of the robust fit (None when not recorded or not one of ours)."""
        return _choice(Loss, (self.robust or {}).get("loss"))

    @property
    def prior_kind(self) -> Prior | None:
        """The prior's kind (None when not recorded or not one of ours)."""
        return _choice(Prior, (self.prior or {}).get("kind"))

    def warnings_except(self, *kinds: FindingKind) -> list[Finding]:
        return [w for w in self.warnings or [] if w.kind not in kinds]

    def to_json(self) -> JsonDoc:
        """The entries as CAL.json holds them (those recorded, in the file's order)."""
        doc: JsonDoc = {}
        for key in ("settings", "prior", "outlier_share"):
            if getattr(self, key) is not None:
                doc[key] = getattr(self, key)
        if self.outlier_blocks is not None:
            doc["outlier_blocks"] = [[a, b] for a, b in self.outlier_blocks]
        if self.robust is not None:
            doc["robust"] = self.robust
        if self.warnings is not None:
            doc["warnings"] = [w.text for w in self.warnings]
        for key in ("outliers_kept", "drift", "adequacy", "terms", "timing", "final"):
            if getattr(self, key) is not None:
                doc[key] = getattr(self, key)
        return doc

    @classmethod
    def from_json(cls, doc: JsonDoc) -> CalibrationReport:
        """The entries of a CAL.json document (those it has). A warning's kind is the one
        whose line this station writes for the recorded figures, else OTHER."""
        blocks = doc.get("outlier_blocks")
        report = cls(
            settings=doc.get("settings"), prior=doc.get("prior"),
            outlier_share=doc.get("outlier_share"),
            outlier_blocks=None if blocks is None else [(int(a), int(b)) for a, b in blocks],
            robust=doc.get("robust"), outliers_kept=doc.get("outliers_kept"),
            drift=doc.get("drift"), adequacy=doc.get("adequacy"), terms=doc.get("terms"),
            timing=doc.get("timing"), final=doc.get("final"))
        if doc.get("warnings") is not None:
            report.warnings = [report._finding(str(text)) for text in doc["warnings"]]
        return report

    def _finding(self, text: str) -> Finding:
        """The Finding of a recorded warning line."""
        known = []
        if self.outlier_share is not None:
            known.append(Finding.many_outliers(self.outlier_share))
        if self.outlier_blocks:
            known.append(Finding.outlier_blocks(self.outlier_blocks))
        if self.outliers_kept:
            known.append(Finding.outliers_kept(len(self.outliers_kept)))
        if self.adequacy and self.adequacy.get("message"):
            known.append(Finding(FindingKind.INADEQUATE, str(self.adequacy["message"])))
        if self.adequacy and self.adequacy.get("pushed"):
            known.append(Finding(FindingKind.PUSHED, str(self.adequacy["pushed"])))
        for finding in known:
            if finding.text == text:
                return finding
        return Finding(FindingKind.OTHER, text)


@dataclass(frozen=True)
class RobustnessSummary:
    """The robust fit's outcome as both front ends show it: the flagged poses (0-based),
    their share, how the fit treated them, the loss, the blocks, the drift and the
    warnings."""

    flagged: list[int]
    share: float
    treatment: str
    loss: Loss | None
    blocks: list[tuple[int, int]] = field(default_factory=list)
    drift: JsonDoc | None = None
    warnings: list[Finding] = field(default_factory=list)

"""The identification's settings: one vocabulary, parsed once where a setting comes in.

Every choice is an enum (`enum.StrEnum`: its value is the word the CLI takes and the JSON
stores, so a file on disk reads as before), and the term families a `TermChoice` (auto,
none, or the families). `Prior`, `Loss` and `Approach` come from `station.model.choices`,
as the calibration's record and the term families read them too. `Settings.__post_init__`
is the door: whatever a front end hands in (the CLI's words, a recorded settings dict,
the TUI's selectors) becomes its enum there, or a StationError that names the choices;
nothing deeper compares strings. `settings_json` and `prior_settings_from_json` are the
record's round trip (CAL.json `settings`).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, TypeVar

from station.errors import StationError
from station.model.calibration_report import JsonDoc
from station.model.choices import FAMILY_ORDER, Approach, Loss, ModelKind, Prior

if TYPE_CHECKING:
    from station.model.terms.statics import Loads


class Method(enum.StrEnum):
    """The estimators (the paper's Table I; `station.identify.methods`)."""

    EKF = "ekf"
    BAS = "bas"
    UKF = "ukf"
    PSO = "pso"
    RBF = "rbf"
    LM = "lm"
    DE = "de"
    SLM = "slm"
    UKF_SLM = "ukf-slm"

    @property
    def is_correction(self) -> bool:
        """The method adds a non-parametric correction instead of identifying the
        kinematics (`rbf`: the nominal model plus radial basis functions)."""
        return self is Method.RBF

    @property
    def gauss_newton_stage(self) -> Method:
        """The Gauss-Newton-family method that refines this method's answer (the robust
        fit's IRLS steps, the joint drift fit, a nested model's start): LM for `lm`, SLM
        for every other method."""
        return Method.LM if self is Method.LM else Method.SLM

    @property
    def refined_by(self) -> Method:
        """The method's converging stage, which runs the later sigma_L rounds."""
        return Method.SLM if self in (Method.UKF_SLM, Method.UKF, Method.EKF) else self

    @property
    def warm_cv_stage(self) -> Method | None:
        """The last stage whose minimum is the method's answer (the CV folds run it alone
        from the full data's answer), or None when the answer depends on the start."""
        return {Method.UKF_SLM: Method.SLM, Method.SLM: Method.SLM,
                Method.LM: Method.LM}.get(self)


class PriorScale(enum.StrEnum):
    """`evidence`: the prior's scale per kind chosen by the data; `fixed`: factor 1."""

    EVIDENCE = "evidence"
    FIXED = "fixed"


Choice = TypeVar("Choice", bound=enum.StrEnum)
UNKNOWN_GEOMETRY_SIGMA_MM = 50.0  # anchor, hook or cable zero nobody measured


@dataclass(frozen=True)
class GeometrySigma:
    """1-sigma uncertainty of the cell's configured geometry, mm (cell config [geometry]:
    anchor_sigma_mm, hook_sigma_mm, cable_zero_sigma_mm). The defaults say "not known":
    poses without a cell configuration (a CSV) come with no measured anchor or hook."""

    anchor_mm: float = UNKNOWN_GEOMETRY_SIGMA_MM
    hook_mm: float = UNKNOWN_GEOMETRY_SIGMA_MM
    cable_zero_mm: float = UNKNOWN_GEOMETRY_SIGMA_MM

    @classmethod
    def from_geometry(cls, geometry: object) -> GeometrySigma:
        """From a cell config's [geometry] (`station.config.cell.GeometryConfig`)."""
        return cls(
            anchor_mm=float(geometry.anchor_sigma_mm),  # type: ignore[attr-defined]
            hook_mm=float(geometry.hook_sigma_mm),  # type: ignore[attr-defined]
            cable_zero_mm=float(geometry.cable_zero_sigma_mm),  # type: ignore[attr-defined]
        )


DEFAULT_METHOD = Method.UKF_SLM
METHODS = tuple(m.value for m in Method)


def choose(kind: type[Choice], value: object, what: str) -> Choice:
    """`value` as a member of `kind`, or a StationError naming the choices."""
    try:
        return kind(value)
    except ValueError:
        raise StationError(f"unknown {what} {value!r} (choose "
                           f"{', '.join(m.value for m in kind)})") from None


@dataclass(frozen=True)
class TermChoice:
    """The term families asked for: `auto` (the ones the data support, `term_select`),
    or the families themselves (canonical order; () is `none`)."""

    auto: bool = True
    families: tuple[str, ...] = ()

    @classmethod
    def parse(cls, text: str, flag: str = "--terms") -> TermChoice:
        """`auto`, `none` or a comma list of families; StationError for anything else
        (an empty list, an unknown family, auto or none among families)."""
        names = [name.strip() for name in (text or "").lower().split(",")]
        if not any(names):
            raise StationError(f"{flag}: give auto, none, or a list of "
                               f"{', '.join(FAMILY_ORDER)}")
        if not all(names):
            raise StationError(f"{flag} {text!r}: an empty name in the list")
        if names == ["auto"]:
            return cls(auto=True)
        if names == ["none"]:
            return cls(auto=False)
        if "auto" in names or "none" in names:
            raise StationError(f"{flag}: auto and none cannot be combined with families")
        return cls.of(tuple(names), flag)

    @classmethod
    def of(cls, value: object, flag: str = "--terms") -> TermChoice:
        """A TermChoice from a TermChoice, "auto", or a sequence of families (the API's and
        the record's forms)."""
        if isinstance(value, TermChoice):
            return value
        if isinstance(value, str):
            return cls.parse(value, flag)
        names = [str(name) for name in value or ()]  # type: ignore[attr-defined]
        unknown = [name for name in names if name not in FAMILY_ORDER]
        if unknown:
            raise StationError(f"{flag}: unknown term family {unknown[0]!r} (choose auto, "
                               f"none, or a list of {', '.join(FAMILY_ORDER)})")
        return cls(False, tuple(f for f in FAMILY_ORDER if f in names))

    def to_json(self) -> str | list[str]:
        return "auto" if self.auto else list(self.families)


AUTO = TermChoice(auto=True)
NO_TERMS = TermChoice(auto=False)


@dataclass(frozen=True)
class Settings:
    """How to identify (module docstring); the string forms of the enums are accepted and
    converted here."""

    method: Method = DEFAULT_METHOD
    model: ModelKind = ModelKind.JOINTS
    cv_folds: int = 10
    seed: int = 0
    robot: str = "irb120"
    hook_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    exclude_outliers: bool = True
    loss: Loss = Loss.TUKEY  # robust MAP M-estimate (tukey, huber); linear: plain fit
    prior: Prior = Prior.TOLERANCE
    length_sigma_mm: float | None = None  # MAP weight of the cable lengths; None: estimated
    geometry_sigma: GeometrySigma = field(default_factory=GeometrySigma)
    terms: TermChoice = AUTO
    prior_scale: PriorScale = PriorScale.EVIDENCE
    approach: Approach = Approach.ROW_ORDER  # how the poses were approached
    payload_kg: float = 0.0  # the loads on the joints (compliance); 0: none known
    payload_com_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    cable_force_n: tuple[float, float] = (0.0, 0.0)
    cable_range_mm: tuple[float, float] = (100.0, 1000.0)
    sensor_sigma_mm: float | None = None  # noise of one pose's length (adequacy); None: unknown
    sensor_sigma_source: str = "not known"

    def __post_init__(self) -> None:
        for name, kind, what in (("method", Method, "method"), ("prior", Prior, "prior"),
                                 ("loss", Loss, "loss"), ("model", ModelKind, "model"),
                                 ("prior_scale", PriorScale, "prior scale"),
                                 ("approach", Approach, "approach")):
            object.__setattr__(self, name, choose(kind, getattr(self, name), what))
        object.__setattr__(self, "terms", TermChoice.of(self.terms))

    @property
    def has_prior(self) -> bool:
        return self.prior is Prior.TOLERANCE

    @property
    def chooses_scale(self) -> bool:
        """The evidence chooses the prior's scale (a prior, and `prior_scale` evidence)."""
        return self.has_prior and self.prior_scale is PriorScale.EVIDENCE

    def loads(self, robot: object) -> Loads:
        """The loads on the joints: the robot's link masses and the cell's payload and
        cable pull."""
        from station.model.terms.statics import Loads  # numpy: not at the parser's start

        return Loads(getattr(robot, "masses", None), self.payload_kg, self.payload_com_mm,
                     self.cable_force_n, self.cable_range_mm)


def settings_json(settings: Settings) -> JsonDoc:
    """The settings a calibration was made with, so it can be reproduced exactly."""
    g = settings.geometry_sigma
    return {
        "method": settings.method.value,
        "model": settings.model,
        "cv_folds": settings.cv_folds,
        "seed": settings.seed,
        "robot": settings.robot,
        "hook_mm": [float(v) for v in settings.hook_mm],
        "exclude_outliers": settings.exclude_outliers,
        "loss": settings.loss.value,
        "prior": settings.prior.value,
        "length_sigma_mm": settings.length_sigma_mm,
        "geometry_sigma": {
            "anchor_mm": g.anchor_mm,
            "hook_mm": g.hook_mm,
            "cable_zero_mm": g.cable_zero_mm,
        },
        "terms": settings.terms.to_json(),
        "prior_scale": settings.prior_scale.value,
        "approach": settings.approach.value,
        "payload_kg": settings.payload_kg,
        "payload_com_mm": [float(v) for v in settings.payload_com_mm],
        "cable_force_n": [float(v) for v in settings.cable_force_n],
        "cable_range_mm": [float(v) for v in settings.cable_range_mm],
        "sensor_sigma_mm": settings.sensor_sigma_mm,
        "sensor_sigma_source": settings.sensor_sigma_source,
    }


def _recorded_terms(terms: object) -> TermChoice:
    """A record's `terms`: "auto", a list of families, or (dataclasses.asdict of Settings)
    a TermChoice's fields."""
    if isinstance(terms, str):
        return TermChoice.parse(terms, "recorded terms")
    if isinstance(terms, dict):
        return AUTO if terms.get("auto") else TermChoice.of(terms.get("families") or (),
                                                             "recorded terms")
    return TermChoice.of(tuple(str(f) for f in terms or ()), "recorded terms")  # type: ignore[attr-defined]


def prior_settings_from_json(doc: JsonDoc) -> dict[str, object]:
    """The prior's Settings fields from a recorded settings dict (`settings_json`, or
    dataclasses.asdict of Settings), as enums. Records from before the prior existed were
    made without one: prior "none"; from before the robust fit, with the plain one: loss
    "linear" (their capped z-score screening is gone); from before the term families and
    the data-chosen prior scale: no terms, the prior scale "fixed". StationError for a
    value no Settings takes."""
    sigma = doc.get("geometry_sigma")
    length = doc.get("length_sigma_mm")
    terms = doc.get("terms", [])
    sensor = doc.get("sensor_sigma_mm")
    return {
        "loss": choose(Loss, str(doc.get("loss", "linear")), "loss"),
        "prior": choose(Prior, str(doc.get("prior", "none")), "prior"),
        "terms": _recorded_terms(terms),
        "prior_scale": choose(PriorScale, str(doc.get("prior_scale", "fixed")), "prior scale"),
        "approach": choose(Approach, str(doc.get("approach", "row order")), "approach"),
        "payload_kg": float(doc.get("payload_kg", 0.0)),
        "payload_com_mm": tuple(float(v) for v in doc.get("payload_com_mm", (0.0, 0.0, 0.0))),
        "cable_force_n": tuple(float(v) for v in doc.get("cable_force_n", (0.0, 0.0))),
        "cable_range_mm": tuple(float(v) for v in doc.get("cable_range_mm", (100.0, 1000.0))),
        "sensor_sigma_mm": None if sensor is None else float(sensor),
        "sensor_sigma_source": str(doc.get("sensor_sigma_source", "not known")),
        "length_sigma_mm": None if length is None else float(length),
        "geometry_sigma": GeometrySigma()
        if not sigma
        else GeometrySigma(
            float(sigma["anchor_mm"]), float(sigma["hook_mm"]), float(sigma["cable_zero_mm"])
        ),
    }

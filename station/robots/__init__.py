"""Robot definitions as data: one TOML file per robot model (nominal DH, joint limits,
the 1-sigma tolerances of its parameters `[tolerances]`, axis speeds and accelerations
`[motion]`, link capsules `[[capsules]]`, and for the statics of joint compliance the
link masses `[masses]`, typical joint stiffness `[stiffness]` and the position
repeatability `[repeatability]`; the hyperprior of the tolerances' data-chosen scale
`[prior_scale]` and the largest correction such a robot can need `[plausible_correction]`).

Adding a 6-axis robot is adding `<key>.toml` here (or passing a path), not new code.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from station.errors import StationError

ROBOTS_DIR = Path(__file__).resolve().parent


@dataclass(frozen=True)
class Tolerances:
    """1-sigma deviation of the real robot from nominal, per kind of parameter, and the
    source of each figure ("assumed" where none was found). mm and deg, as in the file."""

    length_mm: float
    twist_deg: float
    joint_zero_deg: float
    hayati_beta_deg: float
    source: dict[str, str]

    FIELDS = ("length_mm", "twist_deg", "joint_zero_deg", "hayati_beta_deg")

    @classmethod
    def from_toml(cls, table: dict) -> Tolerances:
        values = {key: float(table[key]) for key in cls.FIELDS}
        if not all(v > 0 for v in values.values()):
            raise ValueError("[tolerances] figures must be > 0")
        source = {str(k): str(v) for k, v in dict(table.get("source", {})).items()}
        return cls(**values, source=source)


@dataclass(frozen=True)
class PriorScaleHyperprior:
    """[prior_scale]: the log-normal hyperprior of each tolerance group's data-chosen
    scale, ln(factor) ~ N(0, ln(factor_1sigma)^2), and the source of the figure."""

    factor_1sigma: float
    source: str = ""

    @property
    def log_sigma(self) -> float:
        return float(np.log(self.factor_1sigma))


@dataclass(frozen=True)
class PlausibleCorrection:
    """[plausible_correction]: the largest correction a robot of this kind can need, at the
    flange (mm) and at any joint (deg); a larger one means the calibration is wrong."""

    flange_mm: float
    joint_deg: float
    source: str = ""


DEFAULT_PRIOR_SCALE = PriorScaleHyperprior(3.0, "default: a factor of 3 at one sigma")


@dataclass(frozen=True)
class LinkCapsule:
    """A link's outline for the cable clearance check: the points within `radius_mm` of the
    segment start_mm..end_mm, given in the DH frame `link` (0 = base, i = after joint i)."""

    name: str
    link: int
    start_mm: np.ndarray
    end_mm: np.ndarray
    radius_mm: float


@dataclass(frozen=True)
class LinkMasses:
    """[masses]: each moving link's mass (6,) kg and centre of mass (6, 3) mm in the DH
    frame of that link (frame i moves with joint i)."""

    mass_kg: np.ndarray
    com_mm: np.ndarray
    source: str = ""


@dataclass(frozen=True)
class Robot:
    """A serial 6-axis robot in the standard DH convention (see irb120.toml).

    Lengths in mm, angles in rad (the TOML file holds degrees). `hayati_links` are
    0-based link indices whose deviation set uses the Hayati rotation beta instead of dd.
    """

    key: str
    model: str
    a_mm: np.ndarray
    d_mm: np.ndarray
    alpha_rad: np.ndarray
    theta_offset_rad: np.ndarray
    hayati_links: tuple[int, ...]
    joint_min_deg: np.ndarray
    joint_max_deg: np.ndarray
    tolerances: Tolerances | None = None  # None: the file has no [tolerances]
    tool0_rz_rad: float = 0.0  # tool0 = DH frame 6 * Rz(tool0_rz_rad) (see irb120.toml)
    # [motion]: axis limits of a joint move (None: the file gives none)
    max_speed_deg_s: np.ndarray | None = None
    max_accel_deg_s2: np.ndarray | None = None
    capsules: tuple[LinkCapsule, ...] = ()  # [[capsules]]
    masses: LinkMasses | None = None  # [masses]
    stiffness_nm_per_rad: np.ndarray | None = None  # [stiffness] typical_nm_per_rad (6,)
    repeatability_mm: float | None = None  # [repeatability] pose_mm (ISO 9283 RP)
    prior_scale: PriorScaleHyperprior = DEFAULT_PRIOR_SCALE  # [prior_scale]
    plausible_correction: PlausibleCorrection | None = None  # [plausible_correction]

    @property
    def reach_mm(self) -> float:
        """An upper bound of the flange's distance from the base origin: the sum of the
        link lengths and offsets |a_i| + |d_i| (mm). A tool longer than this is a typo."""
        return float(np.sum(np.abs(self.a_mm)) + np.sum(np.abs(self.d_mm)))

    @property
    def n_joints(self) -> int:
        return int(self.a_mm.shape[0])


def load_robot(name_or_path: str | Path = "irb120") -> Robot:
    """Load a robot by key (a file in station/robots/) or by path to a TOML file."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = ROBOTS_DIR / f"{name_or_path}.toml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in ROBOTS_DIR.glob("*.toml")))
        raise StationError(f"unknown robot {str(name_or_path)!r} (known: {known})")
    try:
        spec = tomllib.loads(path.read_text(encoding="utf-8"))
        dh, limits = spec["dh"], spec["limits"]
        robot = Robot(
            key=spec["robot"]["key"],
            model=spec["robot"]["model"],
            a_mm=np.array(dh["a_mm"], float),
            d_mm=np.array(dh["d_mm"], float),
            alpha_rad=np.radians(dh["alpha_deg"]),
            theta_offset_rad=np.radians(dh["theta_offset_deg"]),
            hayati_links=tuple(int(i) - 1 for i in dh.get("hayati_links", [])),
            joint_min_deg=np.array(limits["min_deg"], float),
            joint_max_deg=np.array(limits["max_deg"], float),
            tolerances=Tolerances.from_toml(spec["tolerances"]) if "tolerances" in spec else None,
            tool0_rz_rad=float(np.radians(spec.get("flange", {}).get("tool0_rz_deg", 0.0))),
            **_motion(spec.get("motion")),
            capsules=tuple(_capsule(c) for c in spec.get("capsules", [])),
            **_statics(spec),
        )
    except (KeyError, TypeError, ValueError, tomllib.TOMLDecodeError) as exc:
        raise StationError(f"{path}: not a valid robot definition ({exc})") from None
    n = robot.n_joints
    shapes = {robot.d_mm.shape, robot.alpha_rad.shape, robot.theta_offset_rad.shape}
    if n != 6 or shapes != {(6,)} or robot.joint_min_deg.shape != (6,):
        raise StationError(f"{path}: expected 6 joints in every DH and limit list")
    for name in ("max_speed_deg_s", "max_accel_deg_s2"):
        value = getattr(robot, name)
        if value is not None and (value.shape != (6,) or not np.all(value > 0)):
            raise StationError(f"{path}: [motion] {name} must be 6 positive numbers")
    masses = robot.masses
    if masses is not None and (masses.mass_kg.shape != (6,) or masses.com_mm.shape != (6, 3)
                               or not np.all(masses.mass_kg >= 0)):
        raise StationError(f"{path}: [masses] mass_kg must be 6 numbers >= 0 and com_mm 6 "
                           f"points of 3 numbers")
    stiffness = robot.stiffness_nm_per_rad
    if stiffness is not None and (stiffness.shape != (6,) or not np.all(stiffness > 0)):
        raise StationError(f"{path}: [stiffness] typical_nm_per_rad must be 6 numbers > 0")
    if robot.repeatability_mm is not None and not robot.repeatability_mm > 0:
        raise StationError(f"{path}: [repeatability] pose_mm must be > 0")
    if not robot.prior_scale.factor_1sigma > 1:
        raise StationError(f"{path}: [prior_scale] factor_1sigma must be > 1")
    plausible = robot.plausible_correction
    if plausible is not None and not (plausible.flange_mm > 0 and plausible.joint_deg > 0):
        raise StationError(f"{path}: [plausible_correction] flange_mm and joint_deg must be > 0")
    for capsule in robot.capsules:
        if not 0 <= capsule.link <= n or capsule.start_mm.shape != (3,) or (
                capsule.end_mm.shape != (3,)) or not capsule.radius_mm >= 0:
            raise StationError(f"{path}: [[capsules]] {capsule.name!r}: link 0..{n}, start_mm "
                               f"and end_mm 3 numbers each, radius_mm >= 0")
    return robot


def _motion(table: dict | None) -> dict:
    if table is None:
        return {}
    return {"max_speed_deg_s": np.array(table["max_speed_deg_s"], float),
            "max_accel_deg_s2": np.array(table["max_accel_deg_s2"], float)}


def _statics(spec: dict) -> dict:
    """[masses], [stiffness] and [repeatability], each optional."""
    out: dict = {}
    if "masses" in spec:
        table = spec["masses"]
        out["masses"] = LinkMasses(np.array(table["mass_kg"], float),
                                   np.array(table["com_mm"], float),
                                   str(table.get("source", "")))
    if "stiffness" in spec:
        out["stiffness_nm_per_rad"] = np.array(spec["stiffness"]["typical_nm_per_rad"], float)
    if "repeatability" in spec:
        out["repeatability_mm"] = float(spec["repeatability"]["pose_mm"])
    if "prior_scale" in spec:
        table = spec["prior_scale"]
        out["prior_scale"] = PriorScaleHyperprior(float(table["factor_1sigma"]),
                                                  str(table.get("source", "")))
    if "plausible_correction" in spec:
        table = spec["plausible_correction"]
        out["plausible_correction"] = PlausibleCorrection(
            float(table["flange_mm"]), float(table["joint_deg"]), str(table.get("source", "")))
    return out


def _capsule(table: dict) -> LinkCapsule:
    return LinkCapsule(name=str(table["name"]), link=int(table["link"]),
                       start_mm=np.array(table["start_mm"], float),
                       end_mm=np.array(table["end_mm"], float),
                       radius_mm=float(table["radius_mm"]))

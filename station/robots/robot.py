"""The robot as data: the `Robot` dataclass and the loader of a robot file (`<key>.toml`).

A robot file holds the nominal DH, joint limits, the 1-sigma tolerances of its parameters
`[tolerances]`, axis speeds and accelerations `[motion]`, link capsules `[[capsules]]`,
and for the statics of joint compliance the link masses `[masses]`, typical joint
stiffness `[stiffness]` and the position repeatability `[repeatability]`; the hyperprior
of the tolerances' data-chosen scale `[prior_scale]` and the largest correction such a
robot can need `[plausible_correction]` (docs/robots.md: where each figure comes from).

A missing or impossible figure is a StationError of one line naming the file and the
figure: a robot file is input, and the CLI turns that into exit 2.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from station.errors import StationError

ROBOTS_DIR = Path(__file__).resolve().parent  # the robot files: <key>.toml
# a published reach and the DH's wrist reach agree this well (relative): ABB rounds the
# reach in a model's name to 10 mm, a reach off by more is a wrong a_i or d_i
REACH_AGREEMENT = 0.01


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
    flange (mm) and at any joint (deg); a larger one means the calibration is wrong.

    With `at_reach_mm` in the file, `flange_mm` there is the figure of a robot of that
    reach and the loaded figure is scaled in proportion to this robot's `[robot] reach_mm`:
    what a joint zero or twist error does at the flange grows with the lever arm, and
    those angle errors dominate an uncalibrated arm's error (`scaled_from` keeps the
    file's figure)."""

    flange_mm: float
    joint_deg: float
    source: str = ""
    scaled_from: tuple[float, float] | None = None  # (file flange_mm, at_reach_mm)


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
    published_reach_mm: float | None = None  # [robot] reach_mm: the product's "/x.xx" reach
    payload_kg: float | None = None  # [robot] payload_kg: rated handling capacity

    @property
    def reach_mm(self) -> float:
        """An upper bound of the flange's distance from the base origin: the sum of the
        link lengths and offsets |a_i| + |d_i| (mm). A tool longer than this is a typo."""
        return float(np.sum(np.abs(self.a_mm)) + np.sum(np.abs(self.d_mm)))

    @property
    def wrist_reach_mm(self) -> float:
        """The wrist centre's largest horizontal distance from axis 1, a_1 + a_2 +
        sqrt(a_3^2 + d_4^2) in mm: what ABB publishes as the reach ("IRB 120-3/0.58")."""
        return float(self.a_mm[0] + self.a_mm[1] + np.hypot(self.a_mm[2], self.d_mm[3]))

    @property
    def n_joints(self) -> int:
        return int(self.a_mm.shape[0])


def load_robot(name_or_path: str | Path = "irb120") -> Robot:
    """Load a robot by key (a file in station/robots/) or by path to a TOML file."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = ROBOTS_DIR / f"{name_or_path}.toml"
    if not path.is_file():
        known = ", ".join(robot_keys())
        raise StationError(f"unknown robot {str(name_or_path)!r} (known: {known})")
    try:
        spec = tomllib.loads(path.read_text(encoding="utf-8"))
        dh, limits = spec["dh"], spec["limits"]
        head = spec["robot"]
        robot = Robot(
            key=str(head["key"]),
            model=str(head["model"]),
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
            published_reach_mm=_optional_float(head, "reach_mm"),
            payload_kg=_optional_float(head, "payload_kg"),
        )
    except KeyError as exc:
        raise StationError(f"{path}: not a valid robot definition (missing {exc})") from None
    except (TypeError, ValueError, tomllib.TOMLDecodeError) as exc:
        raise StationError(f"{path}: not a valid robot definition ({exc})") from None
    _check(robot, path)
    return _scale_plausible(robot, path)


def _check(robot: Robot, path: Path) -> None:
    """StationError (one line) for a figure no robot can have."""
    shapes = {robot.a_mm.shape, robot.d_mm.shape, robot.alpha_rad.shape,
              robot.theta_offset_rad.shape, robot.joint_min_deg.shape, robot.joint_max_deg.shape}
    if shapes != {(6,)}:
        raise StationError(f"{path}: expected 6 joints in every DH and limit list")
    n = robot.n_joints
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
    _check_figures(robot, path)


def _check_figures(robot: Robot, path: Path) -> None:
    """Finite numbers, limits in order, a real upper arm, positive published figures."""
    arrays = {"[dh] a_mm": robot.a_mm, "[dh] d_mm": robot.d_mm,
              "[dh] alpha_deg": robot.alpha_rad, "[dh] theta_offset_deg": robot.theta_offset_rad,
              "[limits] min_deg": robot.joint_min_deg, "[limits] max_deg": robot.joint_max_deg}
    for name, value in arrays.items():
        if not np.all(np.isfinite(value)):
            raise StationError(f"{path}: {name} must be finite numbers")
    if not np.all(robot.joint_min_deg < robot.joint_max_deg):
        raise StationError(f"{path}: [limits] min_deg must be below max_deg on every axis")
    if np.any(np.abs(np.r_[robot.joint_min_deg, robot.joint_max_deg]) > 720.0):
        raise StationError(f"{path}: [limits] beyond +-720 deg: degrees, not radians or mm?")
    if not robot.a_mm[1] > 0:
        raise StationError(f"{path}: [dh] a_mm[2] (the upper arm, axis 2 to axis 3) must be > 0")
    if not all(0 <= i < robot.n_joints for i in robot.hayati_links):
        raise StationError(f"{path}: [dh] hayati_links are link numbers 1..{robot.n_joints}")
    for name in ("published_reach_mm", "payload_kg"):
        value = getattr(robot, name)
        if value is not None and not (np.isfinite(value) and value > 0):
            raise StationError(f"{path}: [robot] {name.replace('published_', '')} must be > 0")
    reach = robot.published_reach_mm
    if reach is not None and not abs(reach - robot.wrist_reach_mm) <= REACH_AGREEMENT * reach:
        raise StationError(f"{path}: [robot] reach_mm {reach:g} disagrees with the DH's wrist "
                           f"reach a1 + a2 + hypot(a3, d4) = {robot.wrist_reach_mm:.1f} mm")


def _scale_plausible(robot: Robot, path: Path) -> Robot:
    """The loaded [plausible_correction] flange_mm: the file's, or scaled by reach (see
    `PlausibleCorrection`)."""
    plausible = robot.plausible_correction
    if plausible is None or plausible.scaled_from is None:
        return robot
    file_mm, at_reach_mm = plausible.scaled_from
    if robot.published_reach_mm is None:
        raise StationError(f"{path}: [plausible_correction] at_reach_mm needs [robot] reach_mm")
    if not at_reach_mm > 0:
        raise StationError(f"{path}: [plausible_correction] at_reach_mm must be > 0")
    scaled = replace(plausible, flange_mm=file_mm * robot.published_reach_mm / at_reach_mm)
    return replace(robot, plausible_correction=scaled)


def _optional_float(table: dict, key: str) -> float | None:
    return None if key not in table else float(table[key])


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
        at_reach = table.get("at_reach_mm")
        flange = float(table["flange_mm"])
        out["plausible_correction"] = PlausibleCorrection(
            flange, float(table["joint_deg"]), str(table.get("source", "")),
            None if at_reach is None else (flange, float(at_reach)))
    return out


def _capsule(table: dict) -> LinkCapsule:
    return LinkCapsule(name=str(table["name"]), link=int(table["link"]),
                       start_mm=np.array(table["start_mm"], float),
                       end_mm=np.array(table["end_mm"], float),
                       radius_mm=float(table["radius_mm"]))


def robot_keys() -> list[str]:
    """The keys of the robot files shipped in station/robots/, sorted."""
    return sorted(p.stem for p in ROBOTS_DIR.glob("*.toml"))

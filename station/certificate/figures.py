"""How every figure of a certificate is rounded and printed: one rule for the JSON and the PDF.

A certificate states each figure at a fixed resolution. The JSON holds the figure already
rounded to it (`round_figure`), and the PDF prints it with the same format spec
(`format_figure`), so the text of the PDF contains exactly `format(json_value, spec)`.
`station verify` rounds its recomputed figures the same way and compares them exactly.

Resolutions (the `formats` block of every certificate repeats them):
  length_mm   ".4f"  lengths, residuals, metrics, mm-unit parameters: 0.1 um
  angle_deg   ".5f"  deg-unit parameters: 1e-5 deg (0.036 arcsec)
  joint_deg   ".2f"  joint angles and joint ranges of the poses, deg
  percent     ".1f"  shares (joint-range coverage), %
  ratio       ".3g"  condition number, 3 significant digits
  duration_s  ".1f"  time spans, s
  compliance_urad_nm  ".3f"  joint compliance terms, urad/(N m)
  ppm         ".2f"  the sensor's scale term, ppm
"""

from __future__ import annotations

import math

FORMATS: dict[str, str] = {
    "length_mm": ".4f",
    "angle_deg": ".5f",
    "joint_deg": ".2f",
    "percent": ".1f",
    "ratio": ".3g",
    "duration_s": ".1f",
    "compliance_urad_nm": ".3f",
    "ppm": ".2f",
}

UNIT_FORMAT = {"mm": "length_mm", "deg": "angle_deg", "urad/Nm": "compliance_urad_nm",
               "ppm": "ppm"}


def round_figure(value: float | None, kind: str) -> float | None:
    """`value` rounded to the resolution of `kind` (None and non-finite stay None)."""
    if value is None or not math.isfinite(value):
        return None
    rounded = float(format(float(value), FORMATS[kind]))
    return rounded + 0.0  # no negative zero: "-0.0000" would not read back as printed


def format_figure(value: float | None, kind: str) -> str:
    """The text of a figure as the certificate prints it ("-" when there is none)."""
    if value is None:
        return "-"
    return format(float(value), FORMATS[kind])


def round_list(values, kind: str) -> list[float | None]:
    return [round_figure(None if v is None else float(v), kind) for v in values]


def L(value: float | None) -> str:  # noqa: N802 - one letter keeps the tables readable
    """A length as the certificate prints it (mm)."""
    return format_figure(value, "length_mm")


def P(value: float | None, unit: str) -> str:  # noqa: N802
    """A parameter value as the certificate prints it in `unit`."""
    return format_figure(value, UNIT_FORMAT[unit])

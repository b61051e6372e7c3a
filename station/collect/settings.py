"""The procedure's tolerances and windows (cell TOML [collect]), checked once."""

from __future__ import annotations

from dataclasses import dataclass, replace

from station.errors import StationError


@dataclass(frozen=True)
class CollectSettings:
    """Tolerances and windows of the procedure (cell TOML [collect]); mm, deg, s."""

    settle_window_s: float = 0.3
    settle_min_readings: int = 8
    settle_length_std_mm: float = 0.03
    settle_joint_ptp_deg: float = 0.015
    settle_timeout_s: float = 5.0
    n_samples: int = 20
    min_samples: int = 10
    sample_interval_s: float = 0.0
    max_read_factor: float = 3.0
    robust: str = "trimmed"  # "median" or "trimmed"
    trim_fraction: float = 0.1  # cut from each end for the trimmed mean
    max_length_spread_mm: float = 0.05
    max_joint_ptp_deg: float = 0.015
    target_tolerance_deg: float | None = 0.05  # unattended; None: not checked
    attended_target_tolerance_deg: float | None = 2.0  # the operator jogs close enough
    cable_range_mm: tuple[float, float] = (100.0, 1000.0)
    max_attempts: int = 3
    move_timeout_s: float = 60.0
    max_consecutive_skips: int = 5
    retry_pause_s: float = 0.2  # after a device error, before the next attempt
    max_outage_s: float = 300.0  # longest wait for a device that stopped answering (outage)
    # Approach every pose from below: first to the target less this on every joint, then
    # up to it, so each joint's lost motion (backlash) always takes the same side. 0: a
    # straight move (unattended only; the operator jogs as taught).
    approach_deg: float = 0.0

    def __post_init__(self) -> None:
        if self.robust not in ("median", "trimmed"):
            raise StationError(f"collect robust={self.robust!r}: choose median or trimmed")
        if not 0 <= self.trim_fraction < 0.5:
            raise StationError(f"collect trim_fraction={self.trim_fraction!r} must be in [0, 0.5)")
        if self.n_samples < 1 or not 1 <= self.min_samples <= self.n_samples:
            raise StationError("collect needs n_samples >= 1 and 1 <= min_samples <= n_samples")
        if self.settle_min_readings < 2:
            raise StationError("collect settle_min_readings must be at least 2")
        if self.max_attempts < 1:
            raise StationError("collect max_attempts must be at least 1")
        if not 0 <= self.approach_deg <= 10:
            raise StationError(f"collect approach_deg={self.approach_deg!r} must be 0..10 deg")
        if not self.max_outage_s >= 0:
            raise StationError(f"collect max_outage_s={self.max_outage_s!r} must be >= 0")
        low, high = self.cable_range_mm
        if not low < high:
            raise StationError(f"collect cable_range_mm {low:g}..{high:g} is empty")

    def time_scaled(self, time_scale: float) -> CollectSettings:
        """The same procedure for a world running `1/time_scale` times faster (the sim):
        the settle window and the sample pacing scale; reading counts do not."""
        return replace(
            self,
            settle_window_s=self.settle_window_s * time_scale,
            sample_interval_s=self.sample_interval_s * time_scale,
            retry_pause_s=self.retry_pause_s * time_scale,
        )

"""Home position and local NED <-> geodetic (WGS-84) conversions.

Local frame: north-east-down with its origin at home (on the ground, at home's AMSL altitude).
The conversion uses the WGS-84 radii of curvature at home (a local tangent plane): the error is
below 1 cm within 1 km of home and grows quadratically, fine for a multirotor's flight area.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

_A = 6378137.0  # WGS-84 semi-major axis, m
_F = 1.0 / 298.257223563
_E2 = _F * (2.0 - _F)

#: PX4 SITL's default home (Zurich, 488 m AMSL): scripts written for PX4 SITL expect it.
DEFAULT_HOME = (47.397742, 8.545594, 488.0)


@dataclass(frozen=True, slots=True)
class Home:
    """Home: latitude and longitude in degrees, altitude in metres above mean sea level."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float

    def __post_init__(self) -> None:
        for v in (self.lat_deg, self.lon_deg, self.alt_amsl_m):
            if not math.isfinite(v):
                raise ValueError("home coordinates must be finite")
        if not -90.0 < self.lat_deg < 90.0:
            raise ValueError(f"home latitude {self.lat_deg} outside (-90, 90) degrees")
        if not -180.0 <= self.lon_deg <= 180.0:
            raise ValueError(f"home longitude {self.lon_deg} outside [-180, 180] degrees")
        if not -500.0 <= self.alt_amsl_m <= 9000.0:
            raise ValueError(f"home altitude {self.alt_amsl_m} m outside [-500, 9000] m AMSL")

    @classmethod
    def parse(cls, text: str) -> Home:
        """``"LAT,LON,ALT"`` (degrees, degrees, metres AMSL); ALT may be left out (0)."""
        parts = [p.strip() for p in text.split(",")]
        if len(parts) not in (2, 3):
            raise ValueError(f"--home expects LAT,LON,ALT, got {text!r}")
        try:
            nums = [float(p) for p in parts]
        except ValueError:
            raise ValueError(f"--home values must be numbers, got {text!r}") from None
        if len(nums) == 2:
            nums.append(0.0)
        return cls(*nums)

    def _radii(self) -> tuple[float, float]:
        s = math.sin(math.radians(self.lat_deg))
        w = math.sqrt(1.0 - _E2 * s * s)
        r_n = _A / w  # prime vertical
        r_m = _A * (1.0 - _E2) / (w * w * w)  # meridian
        return r_m, r_n * math.cos(math.radians(self.lat_deg))

    def ned_to_geodetic(
        self, north_m: float, east_m: float, down_m: float
    ) -> tuple[float, float, float]:
        """Local NED (m) -> (lat deg, lon deg, alt m AMSL)."""
        r_m, r_e = self._radii()
        lat = self.lat_deg + math.degrees(north_m / r_m)
        lon = self.lon_deg + math.degrees(east_m / r_e)
        if lon > 180.0:
            lon -= 360.0
        elif lon < -180.0:
            lon += 360.0
        return lat, lon, self.alt_amsl_m - down_m

    def geodetic_to_ned(
        self, lat_deg: float, lon_deg: float, alt_amsl_m: float
    ) -> tuple[float, float, float]:
        """(lat deg, lon deg, alt m AMSL) -> local NED (m)."""
        r_m, r_e = self._radii()
        dlon = lon_deg - self.lon_deg
        if dlon > 180.0:
            dlon -= 360.0
        elif dlon < -180.0:
            dlon += 360.0
        return (
            math.radians(lat_deg - self.lat_deg) * r_m,
            math.radians(dlon) * r_e,
            self.alt_amsl_m - alt_amsl_m,
        )


def wrap_pi(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi

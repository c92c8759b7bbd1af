"""Monte Carlo localization over a known occupancy map with a sonar ring (ROS-free core).

The learner's state in Bianchi et al. (2008), Sec. 6.3, comes from "Monte Carlo localization (Fox et al,
1999; Sebastian Thrun et al., 2001)" over "a set of 10,000 particles". This module is that filter, in the
style of nav2_amcl (same parameter names where they mean the same):

* motion update: sample odometry motion model, ``alpha1..alpha4`` (Probabilistic Robotics, Table 5.6);
* sensor update: sonar beam model (hit/short/max/rand mixture, Table 6.1) against a precomputed table of
  expected cone ranges over map cells x headings, or a likelihood field (Table 6.3);
* resampling: low-variance sampler (Table 4.4) when the effective sample size falls below a fraction of the
  particle count; the new count comes from KLD-sampling (Fox 2003) between ``min_particles`` and
  ``max_particles``; random particles are injected when the average likelihood collapses (augmented MCL,
  Table 8.3, nav2's ``recovery_alpha_slow/fast``);
* estimate: weighted mean and covariance of the heaviest particle cluster.

Implementation notes (where this departs from nav2_amcl / the textbook):

* The sonar cone is modelled explicitly: the expected range of a beam is the minimum over ``cone_rays``
  rays spread over the cone, cast exactly through the grid (a sonar echoes from the nearest surface in
  its cone). The table holds it for every cell x ``range_table_headings`` headings, quantized to
  ``range_quantum``; a beam looks up its sensor's cell and the nearest heading bin.
* KLD-sampling uses the expected number of occupied bins after ``n`` draws from the weighted set instead of
  counting bins while drawing (see :func:`haql_localization.kernels.kld_sample_count`), so the count can
  be combined with the low-variance sampler.
* Every update runs the sensor model by default (``update_min_d = update_min_a = 0``): in the lockstep loop
  each action must yield one pose. Set them as in nav2 to skip updates after small motions.
* ``alpha5`` (omnidirectional drive) is not used: the Pioneer 2DX is differential drive.
* Random-particle injection (Probabilistic Robotics Table 8.3) with a dead band: the injection probability is
  ``w_diff = max(0, 1 - w_fast / (recovery_threshold * w_slow))`` (Table 8.3 is ``recovery_threshold = 1``;
  with 1 the ordinary variation of the sonar likelihood along a path keeps injecting 10-30 % random
  particles); w_avg is taken over the resampled particles only, not the injected ones (they are a
  proposal, not the belief, and would otherwise sustain the injection). Resampling is forced whenever
  ``w_diff`` is positive, the KLD count accounts for the
  injected particles (they spread over all free-space bins, so a collapse re-grows the set towards
  ``max_particles``). Unlike nav2_amcl, w_slow and w_fast are not reset to 0 after an injection (Table 8.3
  has no reset; with the reset a gradual collapse triggers one tiny injection and then none).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from haql_core.occupancy_map import OccupancyMap
from haql_core.params import ParamError, check_fields, config_field, describe, params_from_dataclass

from . import kernels as K

__all__ = [
    "LocalizationError",
    "MclConfig",
    "MonteCarloLocalization",
    "PoseEstimate",
    "SonarGeometry",
    "odometry_delta",
]


class LocalizationError(ValueError):
    """Bad input to the filter (sizes, NaN/inf, empty map, pose outside the map); the filter state is unchanged."""


def mcl_parameters() -> dict:
    """The :class:`haql_core.params.Param` table of :class:`MclConfig`."""
    return params_from_dataclass(MclConfig)


@dataclass(frozen=True)
class MclConfig:
    """Parameters of :class:`MonteCarloLocalization` (nav2_amcl names where the meaning is the same)."""

    min_particles: int = config_field(
        500, "Lower bound of the KLD-sampling particle count (nav2 ``min_particles``).", 1, 10**7
    )
    max_particles: int = config_field(
        10000,
        "Upper bound of the particle count and size of global localization: 10,000 as in Sec. 6.3 of the paper.",
        1,
        10**7,
    )
    alpha1: float = config_field(
        0.05,
        "Rotation noise from rotation, variance per rad^2 (Probabilistic Robotics Table 5.6 alpha1; nav2 ``alpha1``).",
        0.0,
        10.0,
    )
    alpha2: float = config_field(0.02, "Rotation noise from translation, rad^2 per m^2 (alpha2).", 0.0, 10.0)
    alpha3: float = config_field(0.05, "Translation noise from translation, variance per m^2 (alpha3).", 0.0, 10.0)
    alpha4: float = config_field(0.02, "Translation noise from rotation, m^2 per rad^2 (alpha4).", 0.0, 10.0)
    sensor_model: str = config_field(
        "beam", '``"beam"`` (hit/short/max/rand mixture over the cone range table) or ``"likelihood_field"``.'
    )
    z_hit: float = config_field(0.7, "Mixture weight of the Gaussian hit component (z_hit).", 0.0, 1.0)
    z_short: float = config_field(0.05, "Mixture weight of unexpected short readings (z_short).", 0.0, 1.0)
    z_max: float = config_field(0.05, 'Mixture weight of max-range ("no echo") readings (z_max).', 0.0, 1.0)
    z_rand: float = config_field(0.2, "Mixture weight of uniformly random readings (z_rand).", 0.0, 1.0)
    sigma_hit: float = config_field(
        0.4,
        "Standard deviation of the hit component, m (sigma_hit); also the "
        "likelihood-field Gaussian. Wider than the simulator's 0.03 m range noise on "
        "purpose: the 8 beams' model errors (cone minimum, table quantization) are "
        "correlated, and the product of 8 sharp likelihoods commits global localization "
        "to a wrong cluster. ``haql-mcl-bench --starts 80`` (80 global starts, 150 "
        "actions each): 0.15 m never converged in 15 % of the starts (21.8 % of all "
        "steps wrong), 0.4 m in 2.5 % (7.5 %), at a tracking error of 0.044 m median "
        "instead of 0.024 m.",
        0.0,
        10.0,
        lo_open=True,
    )
    lambda_short: float = config_field(
        0.1, "Rate of the exponential short-reading component, 1/m (lambda_short).", 0.0, 1000.0, lo_open=True
    )
    laser_likelihood_max_dist: float = config_field(
        2.0, "Likelihood field: distances to obstacles are clipped to this value, m (nav2 name kept)."
    )
    pf_err: float = config_field(
        0.05, "KLD-sampling bound on the KL divergence epsilon (Fox 2003; nav2 ``pf_err``).", 0.0, 1.0, lo_open=True
    )
    pf_z: float = config_field(
        0.99,
        "KLD-sampling standard normal quantile z_{1-delta}, used as nav2 uses ``pf_z``.",
        0.0,
        1.0,
        lo_open=True,
        hi_open=True,
    )
    kld_bin_xy: float = config_field(0.5, "KLD / clustering bin size in x and y, m (nav2's kd-tree uses 0.5 m).")
    kld_bin_theta: float = config_field(
        math.radians(10.0), "KLD / clustering bin size in heading, rad (nav2 uses 10 deg)."
    )
    recovery_alpha_slow: float = config_field(
        0.001, "Decay of the slow average likelihood w_slow (Table 8.3 alpha_slow); 0 disables recovery.", 0.0, 1.0
    )
    recovery_alpha_fast: float = config_field(
        0.1, "Decay of the fast average likelihood w_fast (Table 8.3 alpha_fast); 0 disables recovery.", 0.0, 1.0
    )
    recovery_threshold: float = config_field(
        0.2,
        "Inject random particles only when w_fast < recovery_threshold * "
        "w_slow, with probability 1 - w_fast / (recovery_threshold * w_slow); "
        "1.0 is Table 8.3 exactly, lower values ignore the ordinary ups and "
        "downs of the likelihood along a path and react to a real collapse "
        "(kidnapping).",
    )
    resample_interval: int = config_field(
        1, "Consider resampling every this many sensor updates (nav2 ``resample_interval``).", 1, 10**6
    )
    resample_ess_ratio: float = config_field(
        0.5, "Resample when the effective sample size is below this fraction of the particle count."
    )
    update_min_d: float = config_field(
        0.0, "Skip the update unless the odometry moved this far since the last one, m (nav2; 0 = always update)."
    )
    update_min_a: float = config_field(
        0.0, "Skip the update unless the odometry turned this much since the last one, rad (nav2; 0 = always)."
    )
    initial_cov_xx: float = config_field(
        0.25, "Default x variance of :meth:`MonteCarloLocalization.set_initial_pose`, m^2 (nav2 ``initial_cov_xx``)."
    )
    initial_cov_yy: float = config_field(0.25, "Default y variance of the initial pose, m^2.")
    initial_cov_aa: float = config_field((math.pi / 12.0) ** 2, "Default heading variance of the initial pose, rad^2.")
    range_table_headings: int = config_field(
        144,
        "Heading bins of the precomputed expected-range table (144 = 2.5 "
        "deg; cone rays that fall on whole bins, e.g. +-7.5 deg of the "
        "simulator's 15 deg cone with 3 rays, reuse the axis rays and make the "
        "table cheap).",
        1,
        100_000,
    )
    cone_rays: int = config_field(
        3,
        "Rays spread uniformly over the sonar cone; the expected range is their minimum (1 = beam axis only).",
        1,
        1000,
    )
    range_quantum: float = config_field(
        0.02,
        "Quantization step of the range table, m (well below sigma_hit; fewer steps = a cheaper per-update table).",
    )
    pose_table_max_mb: float = config_field(
        512.0,
        "Beam model: precompute the expected ranges of all beams per "
        "robot cell x heading (about 4x faster updates) when that table needs at "
        "most this many MiB; otherwise look up each beam's sensor cell.",
    )
    converged_weight: float = config_field(
        0.9, "The filter counts as converged when the main cluster holds at least this weight ..."
    )
    converged_radius: float = config_field(
        0.3, "... and its position standard deviation sqrt(var_x + var_y) is at most this, m."
    )
    seed: int = config_field(
        0,
        "Seed of the filter's random generator (motion noise, resampling, global "
        "localization); an update given its sensor stamp draws from a generator keyed by (seed, "
        "stamp), see :meth:`MonteCarloLocalization.update`.",
        0,
        2**63 - 1,
    )

    @classmethod
    def describe(cls) -> dict[str, dict]:
        """Return ``{field: {"doc", "range", "read_only", "choices", "default", "type"}}`` for every field."""
        return describe(cls)

    def __post_init__(self):
        def bad(name, why):
            raise LocalizationError(f"MclConfig.{name}: {why} (got {getattr(self, name)!r})")

        try:
            check_fields(self, mcl_parameters())
        except ParamError as exc:
            raise LocalizationError(str(exc)) from None

        for name in ("min_particles", "max_particles", "resample_interval", "range_table_headings", "cone_rays"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                bad(name, "must be a positive integer")
        if self.min_particles > self.max_particles:
            bad("min_particles", f"must not exceed max_particles={self.max_particles}")
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, float) and not math.isfinite(v):
                bad(f.name, "must be finite")
        for name in (
            "alpha1",
            "alpha2",
            "alpha3",
            "alpha4",
            "z_hit",
            "z_short",
            "z_max",
            "z_rand",
            "recovery_alpha_slow",
            "recovery_alpha_fast",
            "update_min_d",
            "update_min_a",
            "initial_cov_xx",
            "initial_cov_yy",
            "initial_cov_aa",
        ):
            if getattr(self, name) < 0:
                bad(name, "must be >= 0")
        for name in (
            "sigma_hit",
            "lambda_short",
            "laser_likelihood_max_dist",
            "pf_err",
            "kld_bin_xy",
            "pose_table_max_mb",
            "kld_bin_theta",
            "range_quantum",
            "converged_radius",
        ):
            if not getattr(self, name) > 0:
                bad(name, "must be > 0")
        if self.z_hit + self.z_short + self.z_max + self.z_rand <= 0:
            bad("z_hit", "z_hit + z_short + z_max + z_rand must be > 0")
        if self.z_rand <= 0 and self.sensor_model == "likelihood_field":
            bad("z_rand", "must be > 0 for the likelihood field")
        if not 0.0 < self.recovery_threshold <= 1.0:
            bad("recovery_threshold", "must be in (0, 1]")
        if not 0.0 <= self.resample_ess_ratio <= 1.0:
            bad("resample_ess_ratio", "must be in [0, 1]")
        if not 0.0 < self.converged_weight <= 1.0:
            bad("converged_weight", "must be in (0, 1]")
        if self.sensor_model not in ("beam", "likelihood_field"):
            bad("sensor_model", "must be 'beam' or 'likelihood_field'")


@dataclass(frozen=True)
class SonarGeometry:
    """The sonar ring: one row ``(x, y, beam angle)`` per sonar in the robot frame, plus the cone parameters.

    Attributes:
        mounts: float64 (n, 3): sonar position (m) and beam axis angle (rad, anticlockwise from +x).
        cone_width: full opening angle of each cone, rad.
        min_range: shortest measurable range, m.
        max_range: longest measurable range, m; a reading of ``max_range`` means "no echo".
    """

    mounts: np.ndarray
    cone_width: float
    min_range: float
    max_range: float

    def __post_init__(self):
        m = np.array(self.mounts, dtype=np.float64, copy=True)
        if m.ndim != 2 or m.shape[1] != 3 or m.shape[0] < 1:
            raise LocalizationError(f"SonarGeometry.mounts: expected shape (n, 3), got {np.shape(self.mounts)}")
        if not np.all(np.isfinite(m)):
            raise LocalizationError("SonarGeometry.mounts: contains NaN or inf")
        m.setflags(write=False)
        object.__setattr__(self, "mounts", m)
        vals = (self.cone_width, self.min_range, self.max_range)
        if not all(math.isfinite(v) for v in vals):
            raise LocalizationError("SonarGeometry: cone_width/min_range/max_range must be finite")
        if not 0.0 <= self.cone_width < 2 * math.pi:
            raise LocalizationError(f"SonarGeometry.cone_width: must be in [0, 2 pi), got {self.cone_width}")
        if not 0.0 <= self.min_range < self.max_range:
            raise LocalizationError(
                f"SonarGeometry: need 0 <= min_range < max_range, got {self.min_range}, {self.max_range}"
            )

    @property
    def n_beams(self) -> int:
        """Number of sonars."""
        return int(self.mounts.shape[0])


@dataclass(frozen=True)
class PoseEstimate:
    """Pose estimate of the filter: mean and covariance of the main particle cluster.

    Attributes:
        x, y, theta: weighted mean (circular for theta), map frame.
        covariance: 3x3 covariance over (x, y, theta) of the main cluster.
        n_particles: particle count after this update (KLD-sampling may change it).
        converged: main cluster holds ``converged_weight`` of the mass and is ``converged_radius`` tight.
        cluster_weight: fraction of the weight in the main cluster.
        ess: effective sample size after the sensor update (before resampling).
    """

    x: float
    y: float
    theta: float
    covariance: np.ndarray
    n_particles: int
    converged: bool
    cluster_weight: float = 1.0
    ess: float = 0.0


def odometry_delta(old, new) -> tuple[float, float, float, float, float]:
    """Decompose the odometry motion old -> new into ``(rot1, trans, rot2, rot1_noise, rot2_noise)``.

    Probabilistic Robotics Table 5.6, lines 2-4, with nav2_amcl's treatment: ``rot1 = 0`` below 1 cm of
    translation, and the noise terms use the rotation folded so that driving backwards is not a half turn.
    """
    dx, dy = new[0] - old[0], new[1] - old[1]
    trans = math.hypot(dx, dy)
    dth = math.remainder(new[2] - old[2], 2 * math.pi)
    rot1 = 0.0 if trans < 0.01 else math.remainder(math.atan2(dy, dx) - old[2], 2 * math.pi)
    rot2 = math.remainder(dth - rot1, 2 * math.pi)
    rot1_noise = min(abs(rot1), abs(math.remainder(rot1 - math.pi, 2 * math.pi)))
    rot2_noise = min(abs(rot2), abs(math.remainder(rot2 - math.pi, 2 * math.pi)))
    return rot1, trans, rot2, rot1_noise, rot2_noise


_TABLE_CACHE: dict = {}


def _range_table(occ_map: OccupancyMap, sonar: SonarGeometry, config: MclConfig) -> np.ndarray:
    """The expected-range table (cached per map content and parameters within the process)."""
    n_off = config.cone_rays
    half = 0.5 * sonar.cone_width
    offsets = np.linspace(-half, half, n_off) if n_off > 1 else np.zeros(1)
    key = (
        occ_map.occupied.tobytes(),
        occ_map.occupied.shape,
        occ_map.resolution,
        occ_map.origin,
        sonar.cone_width,
        sonar.max_range,
        config.range_table_headings,
        n_off,
        config.range_quantum,
    )
    table = _TABLE_CACHE.get(key)
    if table is None:
        table = K.build_range_table(
            np.ascontiguousarray(occ_map.occupied),
            float(occ_map.origin[0]),
            float(occ_map.origin[1]),
            float(occ_map.resolution),
            int(config.range_table_headings),
            offsets.astype(np.float64),
            float(sonar.max_range),
            float(config.range_quantum),
        )
        table.setflags(write=False)
        if len(_TABLE_CACHE) > 4:
            _TABLE_CACHE.clear()
        _TABLE_CACHE[key] = table
    return table


def _pose_table(occ_map: OccupancyMap, sonar: SonarGeometry, config: MclConfig, sensor_table: np.ndarray):
    """The per-pose beam table (see :func:`haql_localization.kernels.build_pose_table`), or None if too big."""
    rows, cols, nh = sensor_table.shape
    if rows * cols * nh * sonar.n_beams * 2 > config.pose_table_max_mb * 2**20:
        return None
    key = ("pose", sensor_table.ctypes.data, sonar.mounts.tobytes())
    table = _TABLE_CACHE.get(key)
    if table is None:
        no_echo = int(math.floor(sonar.max_range / config.range_quantum + 0.5))
        table = K.build_pose_table(
            np.ascontiguousarray(occ_map.occupied),
            sensor_table,
            float(occ_map.origin[0]),
            float(occ_map.origin[1]),
            float(occ_map.resolution),
            sonar.mounts,
            no_echo,
        )
        table.setflags(write=False)
        _TABLE_CACHE[key] = table
    return table


class MonteCarloLocalization:
    """Particle filter localization on an :class:`OccupancyMap` with a sonar ring (see the module docstring).

    Args:
        occupancy_map: the known map (unknown cells count as obstacles, as in the simulator).
        sonar: the sonar ring geometry.
        config: filter parameters; ``config.seed`` seeds the filter's generator.

    Raises:
        LocalizationError: empty map or map without free cells.
    """

    def __init__(self, occupancy_map: OccupancyMap, sonar: SonarGeometry, config: MclConfig | None = None):
        config = MclConfig() if config is None else config
        occ = np.asarray(occupancy_map.occupied, dtype=bool)
        if occ.ndim != 2 or occ.size == 0:
            raise LocalizationError(f"map {occupancy_map.source or '<in memory>'}: the map is empty")
        free = ~occ
        if not free.any():
            raise LocalizationError(f"map {occupancy_map.source or '<in memory>'}: the map has no free cell")
        if sonar.max_range - sonar.min_range < config.range_quantum:
            raise LocalizationError("SonarGeometry: max_range - min_range is below range_quantum")
        self.map = occupancy_map
        self.sonar = sonar
        self.config = config
        self.rng = np.random.default_rng(config.seed)
        self._ox, self._oy = float(occupancy_map.origin[0]), float(occupancy_map.origin[1])
        self._res = float(occupancy_map.resolution)
        self._free = np.ascontiguousarray(free)
        self._free_cells = np.flatnonzero(free.ravel())
        self._mounts = np.ascontiguousarray(sonar.mounts, dtype=np.float64)
        # sensor model precomputation
        if config.sensor_model == "beam":
            self._table = _range_table(occupancy_map, sonar, config)
            self._pose_table = _pose_table(occupancy_map, sonar, config, self._table)
            nz = int(math.floor(sonar.max_range / config.range_quantum + 0.5)) + 1
            zs = np.clip(np.arange(nz) * config.range_quantum, sonar.min_range, sonar.max_range)
            self._z_star = zs
            self._eta_hit, self._eta_short = K.beam_normalizers(
                zs, sonar.min_range, sonar.max_range, config.sigma_hit, config.lambda_short
            )
        else:
            from scipy.ndimage import distance_transform_edt

            d = distance_transform_edt(free) * self._res if occ.any() else np.full(occ.shape, np.inf)
            d = np.minimum(d, config.laser_likelihood_max_dist)
            z_rand_density = config.z_rand / sonar.max_range
            self._field = np.log(config.z_hit * np.exp(-0.5 * (d / config.sigma_hit) ** 2) + z_rand_density)
            self._outside = math.log(z_rand_density)
        # particle buffers (capacity max_particles)
        cap = config.max_particles
        self._particles = np.zeros((cap, 3))
        self._spare = np.zeros((cap, 3))
        self._weights = np.full(cap, 1.0 / cap)
        self._loglik = np.zeros(cap)
        self._cos = np.zeros(cap)  # cos/sin of the headings, kept up to date with the particles
        self._sin = np.zeros(cap)
        self._spare_cos = np.zeros(cap)
        self._spare_sin = np.zeros(cap)
        self._idx = np.zeros(cap, dtype=np.int64)
        self._n = 0
        # clustering / KLD scratch
        bxy, bth = config.kld_bin_xy, config.kld_bin_theta
        self._nbx = int(math.ceil(occupancy_map.width / bxy)) + 1
        self._nby = int(math.ceil(occupancy_map.height / bxy)) + 1
        self._nbt = int(math.ceil(2 * math.pi / bth))
        nbins = self._nbx * self._nby * self._nbt
        fi, fj = np.nonzero(free)
        fx, fy = occupancy_map.cell_to_world(fi, fj)
        xy_bins = np.unique(
            np.floor((fx - self._ox) / bxy).astype(np.int64) * self._nby
            + np.floor((fy - self._oy) / bxy).astype(np.int64)
        )
        self._free_bins = int(xy_bins.size * self._nbt)  # KLD bins that random particles can fall in
        self._labels = np.full(nbins, -1, dtype=np.int64)
        self._bin_w = np.zeros(nbins)
        self._pbin = np.zeros(cap, dtype=np.int64)
        self._touched = np.zeros(cap, dtype=np.int64)
        self._comp_w = np.zeros(cap)
        self._stack = np.zeros(cap, dtype=np.int64)
        self._est = np.zeros(3)
        self._cov = np.zeros((3, 3))
        # filter state
        self._last_odom: tuple[float, float, float] | None = None
        self._w_slow = 0.0
        self._w_fast = 0.0
        self._n_injected = 0
        self._updates = 0
        self._global_pending = False
        self._estimate: PoseEstimate | None = None
        self.global_localization()

    # ---------------------------------------------------------------------------------------------- state
    @property
    def particles(self) -> np.ndarray:
        """Read-only view (n, 3) of the current particles ``(x, y, theta)``."""
        v = self._particles[: self._n]
        v = v.view()
        v.setflags(write=False)
        return v

    @property
    def weights(self) -> np.ndarray:
        """Read-only view (n,) of the normalized particle weights."""
        v = self._weights[: self._n].view()
        v.setflags(write=False)
        return v

    @property
    def n_particles(self) -> int:
        """Current particle count."""
        return self._n

    @property
    def estimate(self) -> PoseEstimate:
        """The latest pose estimate (after the last update or initialisation)."""
        return self._estimate

    def _sample_free(self, m: int, out: np.ndarray) -> None:
        cells = self._free_cells[self.rng.integers(0, self._free_cells.size, size=m)]
        i, j = np.divmod(cells, self.map.cols)
        u = self.rng.random((m, 3))
        out[:m, 0] = self._ox + (j + u[:, 0]) * self._res
        out[:m, 1] = self._oy + (i + u[:, 1]) * self._res
        out[:m, 2] = (u[:, 2] * 2.0 - 1.0) * math.pi

    def _reset_state(self, n: int) -> None:
        self._n = n
        self._weights[:n] = 1.0 / n
        self._w_slow = self._w_fast = 0.0
        self._n_injected = 0
        np.cos(self._particles[:n, 2], out=self._cos[:n])
        np.sin(self._particles[:n, 2], out=self._sin[:n])
        self._estimate = self._compute_estimate()[0]

    def _spread_uniform(self) -> None:
        n = self.config.max_particles
        self._sample_free(n, self._particles)
        self._reset_state(n)

    def global_localization(self) -> None:
        """Spread ``max_particles`` particles uniformly over the free space with uniform headings.

        The last odometry is forgotten: the next update applies no motion (after a reset the odometry
        restarts elsewhere, and a uniform cloud has nothing to move). When that update comes with a sensor
        stamp, the uniform cloud is drawn again from the stamp's generator, so what follows a global
        localization depends only on the seed and the data after it (see :meth:`update`).
        """
        self._spread_uniform()
        self._last_odom = None
        self._updates = 0
        self._global_pending = True

    def set_initial_pose(self, x: float, y: float, theta: float, cov=None) -> None:
        """Draw ``max_particles`` particles from a Gaussian around ``(x, y, theta)``.

        Args:
            x: initial x in the map frame, m.
            y: initial y in the map frame, m.
            theta: initial heading, rad.
            cov: 3x3 covariance over (x, y, theta); default diag(initial_cov_xx, initial_cov_yy, initial_cov_aa).

        Raises:
            LocalizationError: non-finite values, a pose outside the map, or a covariance that is not 3x3 PSD.
        """
        vals = (x, y, theta)
        try:
            vals = tuple(float(v) for v in vals)
        except (TypeError, ValueError):
            raise LocalizationError(f"initial pose: x, y, theta must be numbers, got {vals!r}") from None
        if not all(math.isfinite(v) for v in vals):
            raise LocalizationError(f"initial pose: x, y, theta must be finite, got {vals}")
        if not bool(self.map.contains(vals[0], vals[1])):
            raise LocalizationError(
                f"initial pose: ({vals[0]:.3f}, {vals[1]:.3f}) is outside the map "
                f"[{self._ox}, {self._ox + self.map.width}] x [{self._oy}, {self._oy + self.map.height}]"
            )
        c = self.config
        if cov is None:
            cov = np.diag([c.initial_cov_xx, c.initial_cov_yy, c.initial_cov_aa])
        cov = np.asarray(cov, dtype=np.float64)
        if cov.shape != (3, 3) or not np.all(np.isfinite(cov)):
            raise LocalizationError(f"initial pose: covariance must be a finite 3x3 matrix, got shape {cov.shape}")
        cov = 0.5 * (cov + cov.T)
        evals, evecs = np.linalg.eigh(cov)
        if evals.min() < -1e-9 * max(1.0, abs(evals.max())):
            raise LocalizationError("initial pose: covariance is not positive semi-definite")
        a = evecs * np.sqrt(np.clip(evals, 0.0, None))
        self._global_pending = False
        n = c.max_particles
        e = self.rng.standard_normal((n, 3))
        self._particles[:n] = np.array(vals) + e @ a.T
        self._particles[:n, 2] = K.angle_wrap_ref(self._particles[:n, 2])
        self._reset_state(n)

    # --------------------------------------------------------------------------------------------- update
    def _validate(self, odom_pose, ranges):
        try:
            odom = tuple(float(v) for v in odom_pose)
        except (TypeError, ValueError):
            raise LocalizationError(f"odometry pose must be three numbers (x, y, theta), got {odom_pose!r}") from None
        if len(odom) != 3:
            raise LocalizationError(f"odometry pose must have 3 values (x, y, theta), got {len(odom)}")
        if not all(math.isfinite(v) for v in odom):
            raise LocalizationError(f"odometry pose contains NaN or inf: {odom}")
        try:
            r = np.asarray(ranges, dtype=np.float64)
        except (TypeError, ValueError):
            raise LocalizationError("sonar ranges must be numbers") from None
        if r.ndim != 1 or r.shape[0] != self.sonar.n_beams:
            raise LocalizationError(
                f"sonar ranges: expected {self.sonar.n_beams} values (one per sonar), got shape {r.shape}"
            )
        if not np.all(np.isfinite(r)):
            raise LocalizationError(f"sonar ranges contain NaN or inf: {r.tolist()}")
        return odom, np.ascontiguousarray(r)

    def update(self, odom_pose, ranges, *, force: bool = False, stamp_ns: int | None = None) -> PoseEstimate:
        """One filter step: motion from the odometry delta since the last call, sensor update, resampling.

        Args:
            odom_pose: odometry pose ``(x, y, theta)`` in the odometry frame; the first call (and the first
                after :meth:`global_localization`) applies no motion.
            ranges: one range per sonar, m (clipped to [min_range, max_range]; max_range = no echo).
            force: update even if the motion is below ``update_min_d``/``update_min_a`` (nomotion update).
            stamp_ns: sensor stamp (ns, >= 0). When given, this update draws its random numbers from
                ``default_rng([config.seed, stamp_ns])`` (and redraws a pending global localization from it):
                the filter is then a function of the seed and its inputs alone, whatever it did before the last
                global localization, so two drivers that feed it the same data get the same estimates
                (the node graph and the in-process driver of haql_learner).

        Returns:
            The new :class:`PoseEstimate`.

        Raises:
            LocalizationError: mismatched sizes or non-finite values; the filter state is left unchanged.
        """
        odom, r = self._validate(odom_pose, ranges)
        c = self.config
        if stamp_ns is not None:
            if int(stamp_ns) < 0:
                raise LocalizationError(f"stamp_ns must be >= 0, got {stamp_ns}")
            self.rng = np.random.default_rng([int(c.seed), int(stamp_ns)])
            if self._global_pending:
                self._spread_uniform()
        self._global_pending = False
        if self._last_odom is not None:
            rot1, trans, rot2, rn1, rn2 = odometry_delta(self._last_odom, odom)
            turned = abs(math.remainder(odom[2] - self._last_odom[2], 2 * math.pi))
            moved = trans >= c.update_min_d or turned >= c.update_min_a
            if not moved and not force and (c.update_min_d > 0 or c.update_min_a > 0):
                return self._estimate
            if trans > 0.0 or rot1 != 0.0 or rot2 != 0.0:
                K.sample_motion_odometry(
                    self._particles,
                    self._n,
                    rot1,
                    trans,
                    rot2,
                    rn1,
                    rn2,
                    c.alpha1,
                    c.alpha2,
                    c.alpha3,
                    c.alpha4,
                    self.rng,
                    self._cos,
                    self._sin,
                )
        self._last_odom = odom
        return self._sensor_update(r)

    def _sensor_update(self, r: np.ndarray) -> PoseEstimate:
        c, s, n = self.config, self.sonar, self._n
        if c.sensor_model == "beam":
            table = K.beam_loglik_table(
                r,
                self._z_star,
                self._eta_hit,
                self._eta_short,
                s.min_range,
                s.max_range,
                c.z_hit,
                c.z_short,
                c.z_max,
                c.z_rand,
                c.sigma_hit,
                c.lambda_short,
            )
            if self._pose_table is not None:
                K.pose_beam_log_likelihoods(
                    self._particles,
                    n,
                    self._free,
                    self._pose_table,
                    self._ox,
                    self._oy,
                    self._res,
                    table,
                    self._loglik,
                    self._cos,
                    self._sin,
                )
            else:
                K.beam_log_likelihoods(
                    self._particles,
                    n,
                    self._free,
                    self._table,
                    self._ox,
                    self._oy,
                    self._res,
                    self._mounts,
                    table,
                    self._loglik,
                    self._cos,
                    self._sin,
                )
        else:
            K.field_log_likelihoods(
                self._particles,
                n,
                self._free,
                self._field,
                self._ox,
                self._oy,
                self._res,
                self._mounts,
                np.clip(r, s.min_range, s.max_range),
                s.max_range,
                self._outside,
                self._loglik,
                self._cos,
                self._sin,
            )
        n_inj = self._n_injected if self._n_injected < n else 0
        if n_inj > 0:
            # w_avg over the resampled particles only: the injected ones are a proposal, not the belief, and
            # counting them would lower w_fast and sustain the injection by itself
            ll, w = self._loglik[: n - n_inj], self._weights[: n - n_inj]
            top = float(ll.max())
            w_avg_kept = 0.0
            if top > K.IMPOSSIBLE_LOG_LIKELIHOOD * 0.5:
                w_avg_kept = float(np.sum(w * np.exp(ll - top)) / max(float(w.sum()), 1e-300) * math.exp(top))
        ess, w_avg = K.reweight(self._weights, self._loglik, n)
        self._n_injected = 0
        if n_inj > 0:
            w_avg = w_avg_kept
        # augmented MCL (Probabilistic Robotics Table 8.3; nav2 pf_update_sensor)
        if c.recovery_alpha_slow > 0 and c.recovery_alpha_fast > 0:
            if self._w_slow == 0.0:
                self._w_slow = w_avg
            else:
                self._w_slow += c.recovery_alpha_slow * (w_avg - self._w_slow)
            if self._w_fast == 0.0:
                self._w_fast = w_avg
            else:
                self._w_fast += c.recovery_alpha_fast * (w_avg - self._w_fast)
        estimate, k = self._compute_estimate(ess)
        self._updates += 1
        w_diff = 0.0
        if self._w_slow > 0.0:
            w_diff = max(0.0, 1.0 - self._w_fast / (c.recovery_threshold * self._w_slow))
        if self._updates % c.resample_interval == 0 and (ess < c.resample_ess_ratio * n or w_diff > 0.0):
            n_new = K.kld_sample_count(
                self._comp_w, k, c.pf_err, c.pf_z, c.min_particles, c.max_particles, w_diff, self._free_bins
            )
            self._resample(n_new, w_diff)
            estimate = PoseEstimate(
                estimate.x,
                estimate.y,
                estimate.theta,
                estimate.covariance,
                self._n,
                estimate.converged,
                estimate.cluster_weight,
                estimate.ess,
            )
        self._estimate = estimate
        return estimate

    def _resample(self, n_new: int, w_diff: float) -> None:
        m = int(self.rng.binomial(n_new, w_diff)) if w_diff > 0.0 else 0
        keep = n_new - m
        if keep > 0:
            K.low_variance_resample(self._weights, self._n, keep, float(self.rng.random()), self._idx)
            np.take(self._particles, self._idx[:keep], axis=0, out=self._spare[:keep])
            np.take(self._cos, self._idx[:keep], out=self._spare_cos[:keep])
            np.take(self._sin, self._idx[:keep], out=self._spare_sin[:keep])
        if m > 0:
            self._sample_free(m, self._spare[keep:])
            np.cos(self._spare[keep:n_new, 2], out=self._spare_cos[keep:n_new])
            np.sin(self._spare[keep:n_new, 2], out=self._spare_sin[keep:n_new])
        self._cos, self._spare_cos = self._spare_cos, self._cos
        self._sin, self._spare_sin = self._spare_sin, self._sin
        self._n_injected = m  # the injected particles are the last m
        self._particles, self._spare = self._spare, self._particles
        self._n = n_new
        self._weights[:n_new] = 1.0 / n_new

    def _compute_estimate(self, ess: float | None = None):
        c = self.config
        k, cw = K.cluster_estimate(
            self._particles,
            self._weights,
            self._cos,
            self._sin,
            self._n,
            self._ox,
            self._oy,
            c.kld_bin_xy,
            c.kld_bin_theta,
            self._nbx,
            self._nby,
            self._nbt,
            self._labels,
            self._bin_w,
            self._pbin,
            self._touched,
            self._comp_w,
            self._stack,
            self._est,
            self._cov,
        )
        cov = self._cov.copy()
        converged = bool(cw >= c.converged_weight and math.sqrt(max(cov[0, 0] + cov[1, 1], 0.0)) <= c.converged_radius)
        est = PoseEstimate(
            float(self._est[0]),
            float(self._est[1]),
            float(self._est[2]),
            cov,
            self._n,
            converged,
            float(cw),
            float(self._n if ess is None else ess),
        )
        return est, k

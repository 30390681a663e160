"""``RiskConfig``: one mechanism, parametrised for DUCCT-MPPI and DRA-MPPI.

A plain dataclass with typed fields and defaults, so it works as an OmegaConf
structured config (``OmegaConf.structured(RiskConfig)``) and from a Hydra dict
(``RiskConfig(**cfg)``); string enums are ``str`` fields validated in
``__post_init__`` (a one-line ``ValueError`` naming the key).

Presets (see ``RiskConfig.ducct()`` / ``RiskConfig.dra()``):

* DUCCT-MPPI (paper Sec. IV): ``kernel=erf`` (analytic occupancy of the robot's
  position belief, eq:occ_closed_form), ``normalisation=paper`` (eq:collision_est),
  robot covariance from the one-tube unscented transform.
* DRA-MPPI (Trevisan et al. 2025): ``kernel=disk`` (deterministic disk of radius
  l_robot + l_person), ``normalisation=self`` (pi r^2 * mean of P_joint over the
  samples inside the disk), zero robot covariance. The disk kernel ignores robot_cov.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from ducct.planning.occupancy import FOOTPRINTS, footprint_side

ESTIMATORS = ("grid", "mc")
KERNELS = ("erf", "disk")
NORMALISATIONS = ("paper", "area", "self")
MODELS = ("paper", "exact")
REGIONS = ("square", "disk")
GRID_EVALS = ("interp", "direct")
CONSTRAINTS = ("reject", "cost")


@dataclass
class RiskConfig:
    """Collision-risk estimator settings (docs/design.md §4 and §11).

    estimator: ``grid`` (deterministic quadrature, default) | ``mc`` (the paper's
        Monte Carlo, N_MC uniform samples per step in the rollout box).
    kernel: ``erf`` (DUCCT: closed-form occupancy of the robot belief over the square
        footprint) | ``disk`` (DRA: indicator of the disk of radius l_robot + l_person).
    model: ``paper`` (pedestrian occupancy = Gaussian density of its centre clipped to
        [0, 1], integrated against the kernel; estimator and kernel apply) |
        ``exact`` (issue 7: per pedestrian the probability that the relative position
        lies in ``region``, both uncertainties, closed form / fixed quadrature; the
        estimator, kernel and normalisation do not apply).
    region: exact model's collision region: ``square`` (footprint side, in the
        principal frame of Sigma_p as eq:occ_closed_form) | ``disk`` (radius
        l_robot + l_person).
    footprint: square side: ``paper`` l | ``circumscribed`` 2 l | ``equal_area``
        sqrt(pi) l, l = l_robot + l_person.
    normalisation: factor in front of the sample / cell sum: ``paper`` M / N_MC
        (eq:collision_est; M = the kernel's integral, l^2 or pi r^2) | ``area``
        A_box / N_MC (the unbiased integral) | ``self`` M * sum P_joint k / sum k
        (DRA's mean over the footprint).
    n_mc, mc_chunk: MC samples per step and samples per chunk (memory ~ 6 K T chunk
        floats).
    clip_density: model=paper: pedestrian occupancy P_o = min(1, N(x; mu_o, Sigma_o))
        (true, the paper's P_o in [0, 1]) or the bare density (false, as the official
        DRA-MPPI code: ``dynamic_obstacles.py`` uses 1 - prod(1 - N) unclipped).
    sigma: chance-constraint level (threshold 1 - sigma on P_hat_{k,t}).
    constraint: how the chance constraint acts: ``reject`` (the paper: a rollout with any
        P_hat_{k,t} > 1 - sigma is rejected) | ``cost`` (official DRA-MPPI,
        ``jackal_objective.py``: a running cost constraint_cost * 1[P_hat_{k,t} > 1 - sigma]
        added per step, nothing rejected).
    constraint_cost: the per-step cost of ``constraint=cost`` (official: 20000).
    weight: lambda_risk of eq:risk_penalty (the critic's weight overrides it).
    grid_cells_per_sigma: cells per smallest relevant pedestrian std at each step
        (h_t = sigma_min,t / grid_cells_per_sigma), clamped to [grid_h_min, grid_h_max]
        and coarsened so a step's grid has at most grid_max_cells cells.
    grid_eval: ``interp`` (cell-integrated convolution onto an output lattice
        ``grid_upsample`` times finer than the cells, bilinear interpolation at the
        rollouts: cost independent of K) | ``direct``
        (the same quadrature evaluated exactly at each rollout position: cost ~ K x
        cells, no interpolation error; erf kernel only, disk falls back to interp).
    relevance_sigmas: a pedestrian counts at step t if its mean is within this many
        (largest) stds of the step's box; others contribute < exp(-sigmas^2/2).
    exact_nodes: Gauss-Legendre nodes per piece of the exact model's quadrature.
    exact_tolerance: exact model, Sigma_p > 0 and >= 2 relevant pedestrians: absolute error
        allowed in the expectation over the robot position that couples the pedestrians
        (a Gauss-Hermite order chosen from the robot and pedestrian stds, or adaptive
        cubature where no order suffices; measured worst case 0.0019 at 0.002 on the
        class of scenes in docs/risk-models.md; 1: no conditioning, the independent product
        of the pedestrians' probabilities under Sigma_o + Sigma_p).
    exact_couple_tol: a pedestrian enters the conditioned product at (k, t) only if its
        P_o there exceeds this; the others are independent factors (their coupling error
        is below their P_o), and entries with fewer than two above it keep the product.
    """

    estimator: str = "grid"
    kernel: str = "erf"
    model: str = "paper"
    region: str = "square"
    footprint: str = "paper"
    normalisation: str = "paper"
    l_robot: float = 0.3
    l_person: float = 0.5
    clip_density: bool = True
    sigma: float = 0.95
    constraint: str = "reject"
    constraint_cost: float = 20000.0
    weight: float = 1.0
    n_mc: int = 20000
    mc_chunk: int = 512
    grid_cells_per_sigma: float = 4.0
    grid_h_min: float = 0.005
    grid_h_max: float = 0.05
    grid_max_cells: int = 16384
    grid_eval: str = "interp"
    grid_upsample: int = 2
    relevance_sigmas: float = 6.0
    exact_nodes: int = 20
    exact_tolerance: float = 0.002
    exact_couple_tol: float = 1e-4

    def __post_init__(self) -> None:
        for key, allowed in (
            ("estimator", ESTIMATORS),
            ("kernel", KERNELS),
            ("model", MODELS),
            ("region", REGIONS),
            ("footprint", FOOTPRINTS),
            ("normalisation", NORMALISATIONS),
            ("grid_eval", GRID_EVALS),
            ("constraint", CONSTRAINTS),
        ):
            v = getattr(self, key)
            if v not in allowed:
                raise ValueError(f"risk.{key} must be one of {'|'.join(allowed)}, got {v!r}")
        if not 0.0 < self.sigma < 1.0:
            raise ValueError(f"risk.sigma must be in (0, 1), got {self.sigma}")
        for key in ("l_robot", "l_person", "grid_cells_per_sigma", "grid_h_min", "grid_h_max", "relevance_sigmas"):
            if not getattr(self, key) > 0:
                raise ValueError(f"risk.{key} must be > 0, got {getattr(self, key)}")
        for key in ("n_mc", "mc_chunk", "grid_max_cells", "grid_upsample", "exact_nodes"):
            if int(getattr(self, key)) < 1:
                raise ValueError(f"risk.{key} must be >= 1, got {getattr(self, key)}")
        if not 0.0 <= self.exact_couple_tol < 1.0:
            raise ValueError(f"risk.exact_couple_tol must be in [0, 1), got {self.exact_couple_tol}")
        if not 0.0 < self.exact_tolerance <= 1.0:
            raise ValueError(f"risk.exact_tolerance must be in (0, 1], got {self.exact_tolerance}")
        if not isinstance(self.clip_density, bool):
            raise ValueError(f"risk.clip_density must be true or false, got {self.clip_density!r}")
        if self.constraint_cost < 0:
            raise ValueError(f"risk.constraint_cost must be >= 0, got {self.constraint_cost}")
        if self.weight < 0:
            raise ValueError(f"risk.weight must be >= 0, got {self.weight}")
        if self.grid_h_min > self.grid_h_max:
            raise ValueError(f"risk.grid_h_min must be <= grid_h_max, got {self.grid_h_min} > {self.grid_h_max}")

    # -- derived geometry ---------------------------------------------------------
    @property
    def l_combined(self) -> float:
        """l_robot + l_person: the collision distance (disk radius)."""
        return float(self.l_robot) + float(self.l_person)

    @property
    def side(self) -> float:
        """Square footprint side for ``footprint``."""
        return footprint_side(self.footprint, self.l_robot, self.l_person)

    @property
    def threshold(self) -> float:
        """Rejection threshold 1 - sigma on P_hat_{k,t}."""
        return 1.0 - float(self.sigma)

    @classmethod
    def from_any(cls, cfg=None, **overrides) -> "RiskConfig":
        """Build from None / a RiskConfig / a mapping (e.g. an OmegaConf DictConfig),
        then apply keyword overrides. Unknown keys raise a ValueError naming them."""
        base: dict = {}
        if isinstance(cfg, RiskConfig):
            base = {f.name: getattr(cfg, f.name) for f in fields(cls)}
        elif cfg is not None:
            base = dict(cfg.items()) if hasattr(cfg, "items") else dict(cfg)
        base.update(overrides)
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(base) - known)
        if unknown:
            raise ValueError(f"risk: unknown config key(s) {unknown}; known: {sorted(known)}")
        return cls(**base)

    @classmethod
    def ducct(cls, **overrides) -> "RiskConfig":
        """DUCCT-MPPI as in the paper: erf kernel, paper normalisation."""
        return cls.from_any(dict(kernel="erf", normalisation="paper"), **overrides)

    @classmethod
    def dra(cls, **overrides) -> "RiskConfig":
        """DRA-MPPI: deterministic disk kernel, mean-in-disk (self) normalisation."""
        return cls.from_any(dict(kernel="disk", normalisation="self"), **overrides)

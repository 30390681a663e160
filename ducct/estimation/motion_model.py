"""Odometry motion models of Nav2 AMCL (Probabilistic Robotics Sec. 5.4, table 5.6).

The alphas are *variance* coefficients, as in the book and in Nav2:

* differential (``sample_motion_model_odometry``): the odometry increment between two
  filter updates is decomposed into rot1, trans, rot2 and each part is perturbed by

  ============  ==========================================================
  rot1_hat      rot1 - N(0, a1 rot1^2 + a2 trans^2)             (a1 rot<-rot, a2 rot<-trans)
  trans_hat     trans - N(0, a3 trans^2 + a4 (rot1^2 + rot2^2))  (a3 trans<-trans, a4 trans<-rot)
  rot2_hat      rot2 - N(0, a1 rot2^2 + a2 trans^2)
  ============  ==========================================================

  where the rotations in the noise terms are folded into [0, pi/2] (Nav2 treats
  backward motion like forward motion). a5 is unused.
* omni (Nav2 ``OmniMotionModel``): trans N(0, a3 t^2 + a4 r^2), rot N(0, a1 r^2 + a2 t^2),
  strafe N(0, a4 r^2 + a5 t^2) -- the only model that uses a5.

All functions are vectorised over particles (N, 3) = x, y, yaw.
"""

from __future__ import annotations

import numpy as np


def angle_diff(a, b):
    """Wrapped a - b in (-pi, pi]."""
    d = np.asarray(a) - np.asarray(b)
    return (d + np.pi) % (2.0 * np.pi) - np.pi


def decompose(odom_old: np.ndarray, odom_new: np.ndarray) -> tuple[float, float, float]:
    """(rot1, trans, rot2) of the increment odom_old -> odom_new (odom frame poses)."""
    dx, dy = float(odom_new[0] - odom_old[0]), float(odom_new[1] - odom_old[1])
    dyaw = float(angle_diff(odom_new[2], odom_old[2]))
    trans = float(np.hypot(dx, dy))
    # Nav2: no bearing from two nearly identical positions (in-place rotation)
    rot1 = 0.0 if trans < 0.01 else float(angle_diff(np.arctan2(dy, dx), odom_old[2]))
    rot2 = float(angle_diff(dyaw, rot1))
    return rot1, trans, rot2


def _fold(r: float) -> float:
    """min(|r|, |r - pi|) as Nav2's delta_rot*_noise."""
    return float(min(abs(angle_diff(r, 0.0)), abs(angle_diff(r, np.pi))))


def differential_variances(rot1: float, trans: float, rot2: float, alpha) -> tuple[float, float, float]:
    """Analytic noise variances (var rot1_hat, var trans_hat, var rot2_hat)."""
    a1, a2, a3, a4, _ = (float(a) for a in alpha)
    r1, r2 = _fold(rot1), _fold(rot2)
    return (
        a1 * r1 * r1 + a2 * trans * trans,
        a3 * trans * trans + a4 * (r1 * r1 + r2 * r2),
        a1 * r2 * r2 + a2 * trans * trans,
    )


def sample_differential(
    particles: np.ndarray,
    odom_old: np.ndarray,
    odom_new: np.ndarray,
    alpha,
    rng: np.random.Generator,
) -> np.ndarray:
    """Propagate particles (N, 3) through the odometry increment; returns a new array."""
    rot1, trans, rot2 = decompose(odom_old, odom_new)
    v1, vt, v2 = differential_variances(rot1, trans, rot2, alpha)
    n = particles.shape[0]
    e = rng.standard_normal((n, 3))
    rot1_hat = angle_diff(rot1, np.sqrt(v1) * e[:, 0])
    trans_hat = trans - np.sqrt(vt) * e[:, 1]
    rot2_hat = angle_diff(rot2, np.sqrt(v2) * e[:, 2])
    out = particles.copy()
    h = particles[:, 2] + rot1_hat
    out[:, 0] += trans_hat * np.cos(h)
    out[:, 1] += trans_hat * np.sin(h)
    out[:, 2] = angle_diff(particles[:, 2] + rot1_hat + rot2_hat, 0.0)
    return out


def omni_variances(trans: float, rot: float, alpha) -> tuple[float, float, float]:
    """(var trans, var rot, var strafe) of Nav2's omni model."""
    a1, a2, a3, a4, a5 = (float(a) for a in alpha)
    return (a3 * trans**2 + a4 * rot**2, a1 * rot**2 + a2 * trans**2, a4 * rot**2 + a5 * trans**2)


def sample_omni(
    particles: np.ndarray,
    odom_old: np.ndarray,
    odom_new: np.ndarray,
    alpha,
    rng: np.random.Generator,
) -> np.ndarray:
    dx, dy = float(odom_new[0] - odom_old[0]), float(odom_new[1] - odom_old[1])
    trans = float(np.hypot(dx, dy))
    rot = float(angle_diff(odom_new[2], odom_old[2]))
    vt, vr, vs = omni_variances(trans, rot, alpha)
    n = particles.shape[0]
    e = rng.standard_normal((n, 3))
    bearing = float(angle_diff(np.arctan2(dy, dx), odom_old[2])) + particles[:, 2]
    c, s = np.cos(bearing), np.sin(bearing)
    t_hat = trans + np.sqrt(vt) * e[:, 0]
    r_hat = rot + np.sqrt(vr) * e[:, 1]
    s_hat = np.sqrt(vs) * e[:, 2]
    out = particles.copy()
    out[:, 0] += t_hat * c + s_hat * s
    out[:, 1] += t_hat * s - s_hat * c
    out[:, 2] = angle_diff(particles[:, 2] + r_hat, 0.0)
    return out


MOTION_MODELS = {"differential": sample_differential, "omni": sample_omni}

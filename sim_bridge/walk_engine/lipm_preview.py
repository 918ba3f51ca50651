"""ZMP preview control of the linear inverted pendulum (Kajita et al., ICRA 2003).

The centre of mass moves on a plane at height z_c; along one horizontal axis it is the
cart-table model with the jerk as input:

    x_{k+1} = A x_k + B u_k,  x = (c, c', c''),   p_k = C x_k = c - (z_c / g) c''

where p is the ZMP. The controller minimises sum Q_e e^2 + R u^2 with e = p - p_ref over an
augmented (integral-error) system, and looks ahead ``preview_steps`` samples of the ZMP
reference (Katayama's preview servo). Both horizontal axes share the gains.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_are

GRAVITY_MPS2 = 9.80665


@dataclass(frozen=True)
class PreviewGains:
    """Gains of the preview servo: u = -gi * sum(e) - gx @ x - gd @ p_ref[k+1 : k+1+N]."""

    gi: float
    gx: np.ndarray  # (3,)
    gd: np.ndarray  # (N,)
    a: np.ndarray  # (3, 3)
    b: np.ndarray  # (3,)
    c: np.ndarray  # (3,)


def cart_table_model(dt_s: float, com_height_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The discrete cart-table model (A, B, C) at sample time ``dt_s``."""
    a = np.array([[1.0, dt_s, dt_s**2 / 2.0], [0.0, 1.0, dt_s], [0.0, 0.0, 1.0]])
    b = np.array([dt_s**3 / 6.0, dt_s**2 / 2.0, dt_s])
    c = np.array([1.0, 0.0, -com_height_m / GRAVITY_MPS2])
    return a, b, c


def preview_gains(
    *, dt_s: float, com_height_m: float, preview_steps: int, q_error: float = 1.0, r_jerk: float = 1e-6
) -> PreviewGains:
    """Riccati solution of the augmented system and the preview gains G_d(1..N)."""
    a, b, c = cart_table_model(dt_s, com_height_m)
    # Augmented state (e_k, dx_k): the integral-error servo of Katayama et al. (1985).
    at = np.zeros((4, 4))
    at[0, 0] = 1.0
    at[0, 1:] = c @ a
    at[1:, 1:] = a
    bt = np.concatenate([[c @ b], b]).reshape(4, 1)
    qt = np.zeros((4, 4))
    qt[0, 0] = q_error
    rt = np.array([[r_jerk]])
    p = solve_discrete_are(at, bt, qt, rt)
    inv = 1.0 / (r_jerk + (bt.T @ p @ bt).item())
    k = inv * (bt.T @ p @ at)  # (1, 4)
    gi = float(k[0, 0])
    gx = k[0, 1:].copy()
    ac = at - bt @ k
    it = np.array([[1.0], [0.0], [0.0], [0.0]])
    gd = np.empty(preview_steps)
    gd[0] = -gi
    xt = -ac.T @ p @ it
    for j in range(1, preview_steps):
        gd[j] = inv * (bt.T @ xt).item()
        xt = ac.T @ xt
    return PreviewGains(gi=gi, gx=gx, gd=gd, a=a, b=b, c=c)


class LipmPreviewController:
    """Runs the preview servo for both horizontal axes; one ``step`` per sample.

    The state starts at rest at ``com_xy_m``; ``step(future_zmp)`` takes the ZMP reference
    for samples k+1 .. k+N (shape (N, 2)) and returns the new COM position, velocity and
    acceleration, each (2,).
    """

    def __init__(self, gains: PreviewGains, com_xy_m: np.ndarray) -> None:
        self.gains = gains
        self._x = np.zeros((3, 2))
        self._x[0] = np.asarray(com_xy_m, dtype=float)
        self._error_sum = np.zeros(2)

    @property
    def preview_steps(self) -> int:
        return int(self.gains.gd.shape[0])

    @property
    def com_m(self) -> np.ndarray:
        return self._x[0].copy()

    @property
    def com_velocity_mps(self) -> np.ndarray:
        return self._x[1].copy()

    @property
    def zmp_m(self) -> np.ndarray:
        """The ZMP the cart-table model has now, (2,)."""
        return self.gains.c @ self._x

    def step(self, zmp_ref_now: np.ndarray, future_zmp: np.ndarray) -> np.ndarray:
        """Advance one sample; ``zmp_ref_now`` (2,) is p_ref(k), ``future_zmp`` (N, 2) p_ref(k+1..k+N)."""
        g = self.gains
        self._error_sum += self.zmp_m - np.asarray(zmp_ref_now, dtype=float)
        u = -g.gi * self._error_sum - g.gx @ self._x - g.gd @ np.asarray(future_zmp, dtype=float)
        self._x = g.a @ self._x + np.outer(g.b, u)
        return self._x[0].copy()

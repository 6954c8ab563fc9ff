"""A plain NumPy implementation of the same truth-model wingbeat step, for the
speed ratio printed by ``flapmav bench`` (kept out of the package on purpose).

Vectorised over N vehicles with synchronous wings (uRW = uLW = 0, so both wings
share the segment boundaries): segment-aligned RK4 with the same step counts,
loads (Eq. 2.1-2.10) and flight equations (Eq. 5.1-5.3) as the Rust core.
"""

from __future__ import annotations

import numpy as np


class NumpyBatch:
    def __init__(self, n: int, params, state: np.ndarray, steps_per_beat: int = 80) -> None:
        p = params
        self.n = n
        self.kl, self.kd = p.k_lift(), p.k_drag()
        self.xcp, self.ycp = p.x_cp_m(), p.y_cp_m()
        a = np.radians(p.alpha_deg)
        self.sa, self.ca = np.sin(a), np.cos(a)
        self.roots = (
            np.array([p.root_right_m(), p.root_left_m()])
            if hasattr(p, "root_right_m")
            else np.array(
                [
                    [p.root_dx_right_m, p.body_width_m / 2, p.root_dz_right_m],
                    [p.root_dx_left_m, -p.body_width_m / 2, p.root_dz_left_m],
                ]
            )
        )
        self.m, self.g = p.mass_kg, p.gravity_m_s2
        self.J = np.array([p.inertia_xx_kg_m2, p.inertia_yy_kg_m2, p.inertia_zz_kg_m2])
        self.eps = p.patch_width_rad
        self.omega = p.omega_star_rad_s()
        self.nb = steps_per_beat
        self.x = np.tile(state, (n, 1)).astype(float)

    def _loads(self, lam: float, seg: int, a1: np.ndarray, a2: np.ndarray) -> np.ndarray:
        eps = self.eps
        t1, t2 = np.pi / 2 - eps, 1.5 * np.pi + eps
        da = (a1 - a2 * np.sin(t1)) / np.sin(np.pi / 2 - t1) if eps > 0 else np.zeros_like(a1)
        if seg in (0, 4):
            mu, slope = a2 * np.sin(lam), a2 * np.cos(lam)
        elif seg == 2:
            mu, slope = a1 * np.sin(lam), a1 * np.cos(lam)
        else:
            t = t1 if seg == 1 else t2
            mu, slope = a2 * np.sin(t) + da * np.sin(lam - t), da * np.cos(lam - t)
        mu_dot = slope * self.omega
        amp = {0: a2, 1: da, 2: a1, 3: da, 4: a2}[seg]
        direction = np.where((amp * (-1.0 if seg == 2 else 1.0)) > 0, 1.0, -1.0)
        q = mu_dot**2
        lift, drag = self.kl * q, self.kd * q
        s, c = np.sin(mu), np.cos(mu)
        total = np.zeros((self.n, 6))
        for w, side in ((0, 1.0), (1, -1.0)):
            es = np.stack([np.zeros_like(s), side * c, s], axis=1)
            mv = np.stack([np.zeros_like(s), -direction * side * s, direction * c], axis=1)
            f = np.stack([lift, -drag * mv[:, 1], -drag * mv[:, 2]], axis=1)
            r = self.roots[w] + self.ycp * es + self.xcp * (self.sa * np.array([1.0, 0, 0]) + self.ca * mv)
            total[:, :3] += f
            total[:, 3:] += np.cross(r, f)
        return total

    def _deriv(self, x: np.ndarray, loads: np.ndarray) -> np.ndarray:
        phi, th, psi, u, v, w, p, q, r = (x[:, k] for k in range(3, 12))
        sf, cf, st, ct, sp, cp = np.sin(phi), np.cos(phi), np.sin(th), np.cos(th), np.sin(psi), np.cos(psi)
        r00, r01, r02 = cp * ct, sp * cf + cp * st * sf, sp * sf - cp * st * cf
        r10, r11, r12 = -sp * ct, cp * cf - sp * st * sf, cp * sf + sp * st * cf
        r20, r21, r22 = st, -ct * sf, ct * cf
        d = np.empty_like(x)
        d[:, 0] = r00 * u + r10 * v + r20 * w
        d[:, 1] = r01 * u + r11 * v + r21 * w
        d[:, 2] = r02 * u + r12 * v + r22 * w
        d[:, 3] = (cp * p - sp * q) / ct
        d[:, 4] = sp * p + cp * q
        d[:, 5] = (-cp * p + sp * q) * st / ct + r
        d[:, 6] = r * v - q * w + loads[:, 0] / self.m - self.g * r00
        d[:, 7] = p * w - r * u + loads[:, 1] / self.m - self.g * r10
        d[:, 8] = q * u - p * v + loads[:, 2] / self.m - self.g * r20
        jx, jy, jz = self.J
        d[:, 9] = (loads[:, 3] - (q * r * jz - r * q * jy)) / jx
        d[:, 10] = (loads[:, 4] - (r * p * jx - p * r * jz)) / jy
        d[:, 11] = (loads[:, 5] - (p * q * jy - q * p * jx)) / jz
        return d

    def step(self, a1: np.ndarray, a2: np.ndarray) -> None:
        """One wingbeat with per-vehicle amplitudes (both wings alike, u = 0)."""
        eps = self.eps
        bounds = [0.0, np.pi / 2 - eps, np.pi / 2, 1.5 * np.pi, 1.5 * np.pi + eps, 2 * np.pi]
        h_max = 2 * np.pi / self.omega / self.nb
        for seg in range(5):
            lo, hi = bounds[seg], bounds[seg + 1]
            if hi <= lo:
                continue
            dt = (hi - lo) / self.omega
            n = max(1, int(np.ceil(dt / h_max - 1e-9)))
            h = dt / n
            for i in range(n):
                lam0 = lo + i * h * self.omega
                f0 = self._loads(lam0, seg, a1, a2)
                fm = self._loads(lam0 + 0.5 * h * self.omega, seg, a1, a2)
                f1 = self._loads(lam0 + h * self.omega, seg, a1, a2)
                x = self.x
                k1 = self._deriv(x, f0)
                k2 = self._deriv(x + 0.5 * h * k1, fm)
                k3 = self._deriv(x + 0.5 * h * k2, fm)
                k4 = self._deriv(x + h * k3, f1)
                self.x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

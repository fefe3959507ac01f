"""Independent NumPy EKF and additive UKF, written from the paper's equations (3.3)-(3.4),
(4.1)-(4.4) and FilterPy's conventions, not from the Rust code. Tests only.

Convention (as fastarm): (x0, P0) describe the first row's time; the first row gets an update
only, each later row a predict over its time step and then an update.
"""

import numpy as np

from .fivebar_numpy import rk4


def rk4_map(f, x, u, h):
    return rk4(f, x, u, h)


def complex_step_jacobian(f, x, u, h):
    """Jacobian of the RK4 map by complex-step differentiation: exact to rounding."""
    n = len(x)
    step = 1e-30
    jac = np.empty((n, n))
    for j in range(n):
        probe = x.astype(complex)
        probe[j] += 1j * step
        jac[:, j] = rk4_map(f, probe, u, h).imag / step
    return jac


def ekf(f, H, x0, P0, Q, R, t, z, u):
    """EKF with a linear measurement z = H x + v; Joseph-form update. Returns (means, covariances)."""
    x, P = np.array(x0, float), np.array(P0, float)
    means, covs = [], []
    for k in range(len(t)):
        if k:
            A = complex_step_jacobian(f, x, u[k - 1], t[k] - t[k - 1])
            x = rk4_map(f, x, u[k - 1], t[k] - t[k - 1])
            P = A @ P @ A.T + Q
        S = H @ P @ H.T + R
        K = np.linalg.solve(S, H @ P).T
        x = x + K @ (z[k] - H @ x)
        I_KH = np.eye(len(x)) - K @ H
        P = I_KH @ P @ I_KH.T + K @ R @ K.T
        means.append(x.copy())
        covs.append(P.copy())
    return np.array(means), np.array(covs)


def merwe_weights(n, alpha, beta, kappa):
    lam = alpha**2 * (n + kappa) - n
    wm = np.full(2 * n + 1, 0.5 / (n + lam))
    wc = wm.copy()
    wm[0] = lam / (n + lam)
    wc[0] = lam / (n + lam) + 1 - alpha**2 + beta
    return lam, wm, wc


def sigma_points(x, P, lam):
    n = len(x)
    L = np.linalg.cholesky((n + lam) * P)
    return np.vstack([x, x + L.T, x - L.T])


def ukf_additive(f, H, x0, P0, Q, R, t, z, u, alpha, beta, kappa):
    """Additive-noise UKF in FilterPy's form: after the predict the sigma points are redrawn
    from (x⁻, P⁻), and those are mapped through h."""
    n = len(x0)
    lam, wm, wc = merwe_weights(n, alpha, beta, kappa)
    x, P = np.array(x0, float), np.array(P0, float)
    means, covs = [], []
    for k in range(len(t)):
        if k:
            propagated = np.array([rk4_map(f, s, u[k - 1], t[k] - t[k - 1]) for s in sigma_points(x, P, lam)])
            x = wm @ propagated
            d = propagated - x
            P = d.T @ np.diag(wc) @ d + Q
        sigmas = sigma_points(x, P, lam)
        zs = sigmas @ H.T
        zbar = wm @ zs
        dz, dx = zs - zbar, sigmas - x
        S = dz.T @ np.diag(wc) @ dz + R
        Pxz = dx.T @ np.diag(wc) @ dz
        K = Pxz @ np.linalg.inv(S)
        x = x + K @ (z[k] - zbar)
        P = P - K @ S @ K.T
        means.append(x.copy())
        covs.append(P.copy())
    return np.array(means), np.array(covs)

"""An independent NumPy implementation of the five-bar model (2.5) and of RK4, written from
the paper's equations and tables, not from the Rust code. Used to check the core."""

import numpy as np

# Tables 1 and 2.
m = np.array([0.288, 0.0324, 0.3702, 0.2981])
l1, l2 = 0.33, 0.12
lc = np.array([0.166, 0.06, 0.166, 0.075])
inertia = np.array([1.0, 2.0, 1.0, 2.0])
K = np.array([100.0, 200.0])
B = np.array([0.1, 0.15])
J = np.array([1.0, 1.5])
g = 9.8

d11 = m[0] * lc[0] ** 2 + m[2] * lc[2] ** 2 + m[3] * l1**2 + inertia[0] + inertia[2]
d22 = m[1] * lc[1] ** 2 + m[2] * l2**2 + m[3] * lc[3] ** 2 + inertia[1] + inertia[3]
c1 = m[0] * lc[0] + m[2] * lc[2] + m[3] * l1
c2 = m[1] * lc[1] - m[3] * lc[3] + m[2] * l2


def paper_rhs(x, u):
    """(2.5) with x6' using k2 (erratum 2)."""
    x1, x2, x3, x4, x5, x6, x7, x8 = x[:8]
    dx5 = (-g * np.cos(x1) * c1 - K[0] * (x1 - x3)) / d11
    dx6 = (-g * np.cos(x2) * c2 - K[1] * (x2 - x4)) / d22
    dx7 = (u[0] - B[0] * x7 - K[0] * (x3 - x1)) / J[0]
    dx8 = (u[1] - B[1] * x8 - K[1] * (x4 - x2)) / J[1]
    dx9 = (g * x5 * np.sin(x1) * c1 - K[0] * (x5 - x7)) / d11
    dx10 = (g * x6 * np.sin(x2) * c2 - K[1] * (x6 - x8)) / d22
    dx11 = (g * dx5 * np.sin(x1) * c1 + g * x5**2 * np.cos(x1) * c1 - K[0] * (dx5 - dx7)) / d11
    dx12 = (g * dx6 * np.sin(x2) * c2 + g * x6**2 * np.cos(x2) * c2 - K[1] * (dx6 - dx8)) / d22
    return np.array([x5, x6, x7, x8, dx5, dx6, dx7, dx8, dx9, dx10, dx11, dx12])


def consistent_rhs(x, u):
    return paper_rhs(np.concatenate([x, np.zeros(4)]), u)[:8]


def rk4(f, x, u, h):
    k1 = f(x, u)
    k2 = f(x + 0.5 * h * k1, u)
    k3 = f(x + 0.5 * h * k2, u)
    k4 = f(x + h * k3, u)
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def simulate(x0, u, dt, substeps, n):
    """States at n samples, RK4 with `substeps` equal substeps per sample."""
    states = [np.asarray(x0, float)]
    for _ in range(n - 1):
        x = states[-1]
        for _ in range(substeps):
            x = rk4(consistent_rhs, x, u, dt / substeps)
        states.append(x)
    return np.array(states)

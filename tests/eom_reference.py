"""Eq. (15) assembled from the simulator's reference kinematics, for tests of the fast paths."""
import numpy as np


def reference_terms(model, q, qd, F_d):
    """(M, bias) with M = J^T W J and bias = J^T W (dJ/dt) qd + J^T g_m + K q + D qd - Q_d,
    Q_d = F_d J_tip,y^T, from ``model._kinematics_reference`` (not from the fitted maps)."""
    N, n_q = model.n, model.n_q
    kin = model._kinematics_reference(q, qd)
    J = kin.J.reshape(8 * N, n_q)
    M = J.T @ model.W @ J
    tip = np.zeros((N, 4, 2))
    tip[-1, :, 1] = model.psiL[-1]
    bias = (J.T @ (model.W @ kin.a0.reshape(-1) + model.gm - F_d * tip.reshape(-1))
            + model.K @ q + model.D @ qd)
    return M, bias

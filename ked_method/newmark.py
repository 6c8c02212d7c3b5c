"""Fixed-step Newmark integration (average acceleration) of M(t) Q'' + C(t) Q' + K(t) Q = f(t).

The matrices are assembled for a chunk of steps at once by a callback; per step the update
x_{n+1} = B x_n + G (g_n - D_n x_n) on x = [Q; Q'; Q''] needs only matrix-vector products, its
matrices built with batched numpy (one batched inverse per chunk), so the per-step Python work is
a few small matrix-vector products. The average-acceleration
rule is unconditionally stable and conserves the energy of a free undamped constant system.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

Assemble = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]
Inverse = Callable[[np.ndarray], np.ndarray]

GAMMA, BETA = 0.5, 0.25


def integrate(assemble: Assemble, n_steps: int, h: float,
              q0: np.ndarray | None = None, v0: np.ndarray | None = None,
              inverse: Inverse = np.linalg.inv, chunk_bytes: float = 8e6
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Q, Q', Q'' at steps 0..n_steps (time index i = t_i / h) from q0, v0 (default rest).

    assemble(indices) returns M, C, K (len, N, N) and f (len, N) at those time indices;
    inverse inverts a stack of effective matrices (a structured one can be faster).
    """
    M0, C0, K0, f0 = assemble(np.array([0]))
    N = M0.shape[1]
    q = np.zeros(N) if q0 is None else np.asarray(q0, float)
    v = np.zeros(N) if v0 is None else np.asarray(v0, float)
    # consistent initial acceleration (least squares: massless DOFs have none)
    a = np.linalg.lstsq(M0[0], f0[0] - C0[0] @ v - K0[0] @ q, rcond=None)[0]
    X = np.empty((n_steps + 1, 3 * N))
    X[0] = np.concatenate([q, v, a])
    chunk = max(1, int(chunk_bytes / (8 * 10 * N * N)))
    eye = np.eye(N)
    gq, gv = BETA * h * h, GAMMA * h
    # predictor [Q*; V*] = P x_n; a_{n+1} = g - Sinv [K C] P x_n = g - D x_n; x_{n+1} = B x_n + G a_{n+1}
    P = np.block([[eye, h * eye, (0.5 - BETA) * h * h * eye], [0 * eye, eye, (1 - GAMMA) * h * eye]])
    B = np.vstack([P, np.zeros((N, 3 * N))])
    G = np.vstack([gq * eye, gv * eye, eye])
    x = X[0]
    for start in range(1, n_steps + 1, chunk):
        idx = np.arange(start, min(start + chunk, n_steps + 1))
        M, C, K, f = assemble(idx)
        Sinv = inverse(M + gv * C + gq * K)
        KC = np.concatenate([K, C], axis=2)
        D = ((Sinv @ KC).reshape(-1, 2 * N) @ P).reshape(len(idx), N, 3 * N)
        g = (Sinv @ f[..., None])[..., 0]
        for Di, gi, i in zip(D, g, idx):  # the only per-step work: two small products
            x = B.dot(x) + G.dot(gi - Di.dot(x))
            X[i] = x
    return X[:, :N], X[:, N:2 * N], X[:, 2 * N:]

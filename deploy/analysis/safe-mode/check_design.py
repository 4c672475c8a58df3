import numpy as np, fpmodel as fm
P = fm.params()
near, far = fm.equilibria(P)
print("roots", near, far, "s:", near-0.6, far-0.6, "Omega", fm.omega(P))
for rho in (near, far):
    K, A, B = fm.lqr(P, rho, P[5])
    An, Bn = fm.jacobian(P, fm.eq_state(P, rho), P[5])
    print("rho", rho, "max|A-Anum|", np.abs(A-An).max(), "K", np.array2string(K, precision=5))
    print(" eig A", np.round(np.linalg.eigvals(A), 6))
    print(" eig A-BK", np.round(np.linalg.eigvals(A - np.outer(B, K)), 6))
# paper's far K at rounded 0.7000
K, A, B = fm.lqr(P, 0.7, P[5]); print("paper-point far K", K)

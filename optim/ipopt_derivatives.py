"""Closed-form derivatives of the IPOPT formulation (`optim.ipopt.IpoptFormulation`).

The eigen, harmonic and static blocks are bilinear: their matrices are affine in the rates, so
their Jacobian and Lagrangian Hessian are written down once instead of differentiated through
the assembly, and the square eigenpair block's Hessian has a closed form too. The formulation
inherits these methods; they read its scaled matrices and blocks.
"""

from __future__ import annotations

import numpy as np


class _NotAffine(Exception):
    """A block matrix is not affine in the rate variables (closed-form derivatives invalid)."""


def _sparse_dm(a: np.ndarray):
    """CasADi DM holding only the nonzeros of a dense numpy matrix (exact zeros dropped)."""
    import casadi as ca

    rows, cols = np.nonzero(a.T)  # column-major (CCS) order
    sp = ca.Sparsity.triplet(a.shape[0], a.shape[1], cols.tolist(), rows.tolist())
    return ca.DM(sp, a.T[rows, cols].tolist())


def _sx_from_triplets(ca, shape, entries):
    """Sparse SX matrix from (row, col, scalar SX) entries; repeated positions are summed."""
    if not entries:
        return ca.SX(*shape)
    merged: dict[tuple[int, int], object] = {}
    for r, c, v in entries:
        merged[(r, c)] = merged[(r, c)] + v if (r, c) in merged else v
    rc = np.array(list(merged), dtype=np.int64).reshape(-1, 2)
    order = np.lexsort((rc[:, 0], rc[:, 1]))  # column-major (CCS) order
    values = list(merged.values())
    sp = ca.Sparsity.triplet(shape[0], shape[1], rc[order, 0].tolist(), rc[order, 1].tolist())
    return ca.SX(sp, ca.vertcat(*[values[i] for i in order]))


class ClosedFormDerivatives:
    """Derivative builders mixed into IpoptFormulation."""

    def _bilinear_derivatives(self, X, objective, G) -> dict:
        """Constraint Jacobian and Lagrangian Hessian with the bilinear blocks in closed form.

        Eigen residual Ks(x)P − MsP·diag(μ), harmonic [[A, −B], [B, A]]y − b and static
        Kst(x)w − b have matrices affine in the rates x: Mᵢ = ∂M/∂xᵢ are numbers (evaluated
        once), so ∂(M y)/∂y = M(x), ∂(M y)/∂xᵢ = Mᵢy and the only Hessian terms are the cross
        terms ∂²(λᵀMy)/∂xᵢ∂y = Mᵢᵀλ (and −Msλ_c between μ_c and φ_c). Differentiating these
        blocks through the assembly would dominate the build time; the other rows and the
        objective are differentiated by CasADi.
        """
        ca, n = self.ca, self.n
        N, m_g = X.shape[0], G.shape[0]
        nv = self._blocks["rates"].size  # rates come first in X
        x_mx = self._x_parts[0]
        full = ca.Function("nlp_all", [X], [objective, G]).expand()
        xs, lf, lg = ca.SX.sym("x", N), ca.SX.sym("lam_f"), ca.SX.sym("lam_g", m_g)
        f_sx, g_sx = full(xs)
        affine_cache: dict[int, tuple] = {}

        def affine(M):
            """(M(x) as SX, [∂M/∂xᵢ as sparse DM]) for an MX matrix affine in the rates."""
            key = id(M)
            if key not in affine_cache:
                fn = ca.Function("m", [x_mx], [ca.densify(M)])
                M0 = np.array(fn(np.zeros(nv)).full())
                dense = [np.array(fn(np.eye(nv)[:, i]).full()) - M0 for i in range(nv)]
                probe = np.linspace(0.5, 1.5, nv)  # affinity check at one more point
                if not np.allclose(np.array(fn(probe).full()),
                                   M0 + sum(p * d for p, d in zip(probe, dense, strict=True)),
                                   rtol=1e-12, atol=1e-12 * max(1.0, np.abs(M0).max())):
                    raise _NotAffine
                # M(x) = M₀ + Σ xᵢMᵢ as one sparse product: a third of the operations of the
                # assembly it replaces, in every evaluation of g and of its Jacobian
                stack = _sparse_dm(np.column_stack([M0.reshape(-1, order="F")]
                                                   + [d.reshape(-1, order="F") for d in dense]))
                m_sx = ca.reshape(ca.mtimes(stack, ca.vertcat(1, xs[:nv])), *M0.shape)
                affine_cache[key] = (ca.sparsify(m_sx), [_sparse_dm(d) for d in dense])
            return affine_cache[key]

        jac: list = []  # (row, col, SX) of the closed-form rows
        cross: list = []  # (row, col, SX), row < col: Hessian cross terms

        def add(target, r0, c0, M):
            rows, cols = M.sparsity().get_triplet()
            for r, c, v in zip(rows, cols, M.nonzeros(), strict=True):
                target.append((r0 + r, c0 + c, v))

        deep = np.zeros(m_g, dtype=bool)
        Ms = _sparse_dm(self.Ms)
        for blk in self._bilinear:
            r0 = self._g_index[blk["rows"]].start
            if blk["kind"] == "eig":
                ph, mu_b = self._blocks["phi"], self._blocks["mu"]
                m = mu_b.size
                P = ca.reshape(xs[ph.slice], n, m)
                mu = xs[mu_b.slice]
                Lam = ca.reshape(lg[r0: r0 + n * m], n, m)
                K, Ki = affine(blk["K"])
                g_sx[r0: r0 + n * m] = ca.vec(ca.mtimes(K, P) - ca.mtimes(Ms, P) @ ca.diag(mu))
                for c in range(m):
                    add(jac, r0 + n * c, ph.start + n * c, K - mu[c] * Ms)
                    add(jac, r0 + n * c, mu_b.start + c, -ca.mtimes(Ms, P[:, c]))
                    add(cross, mu_b.start + c, ph.start + n * c, -ca.mtimes(Ms, Lam[:, c]).T)
                KPL = ca.mtimes(ca.vertcat(*Ki), ca.horzcat(P, Lam))  # [KᵢP, KᵢΛ], all i
                add(jac, r0, 0, ca.horzcat(*[ca.vec(KPL[i * n:(i + 1) * n, :m])
                                             for i in range(nv)]))
                add(cross, 0, ph.start, ca.horzcat(*[ca.vec(KPL[i * n:(i + 1) * n, m:])
                                                     for i in range(nv)]).T)
                deep[r0: r0 + n * m] = True
            else:
                yb = self._blocks[blk["y"]]
                if blk["kind"] == "harmonic":  # rows [re; im] = [[A, −B], [B, A]] [yr; yi]
                    K, Ki = affine(blk["K"])  # A = Ks − Ω²Ms, B = Hs + ΩCs (Cs numeric)
                    Hm, Hi = affine(blk["H"])
                    Om = blk["Om"]
                    A = ca.sparsify(K - Om**2 * Ms)
                    Cs = blk["C"]  # constant: fixed geometry, no modal damping on this path
                    Cs = np.array(ca.evalf(Cs).full()) if isinstance(Cs, ca.MX) else Cs
                    Bm = ca.sparsify(Hm + Om * _sparse_dm(np.asarray(Cs, dtype=float)))
                    M = ca.blockcat([[A, -Bm], [Bm, A]])
                    Mi = [ca.blockcat([[a, -b], [b, a]]) for a, b in zip(Ki, Hi, strict=True)]
                else:
                    M, Mi = affine(blk["K"])
                size = yb.size
                y, lam = xs[yb.slice], lg[r0: r0 + size]
                g_sx[r0: r0 + size] = ca.mtimes(M, y) - ca.DM(blk["b"])
                add(jac, r0, yb.start, M)
                # column i of each: Mᵢy and Mᵢᵀλ, every i in one product
                add(jac, r0, 0, ca.reshape(ca.mtimes(ca.vertcat(*Mi), y), size, nv))
                add(cross, 0, yb.start,
                    ca.reshape(ca.mtimes(ca.vertcat(*[Md.T for Md in Mi]), lam), size, nv).T)
                deep[r0: r0 + size] = True
        rest = ca.vertcat(*[0 if deep[r] else g_sx[r] for r in range(m_g)])
        J = _sx_from_triplets(ca, (m_g, N), jac) + ca.jacobian(rest, xs)
        lag_rest = lf * f_sx + ca.dot(ca.vertcat(*[0 if deep[r] else lg[r]
                                                   for r in range(m_g)]), g_sx)
        C = _sx_from_triplets(ca, (N, N), cross)
        H = ca.hessian(lag_rest, xs)[0] + C + C.T
        p = ca.SX.sym("p", 0)
        return {"nlp": ca.Function("nlp", [xs, p], [f_sx, g_sx], ["x", "p"], ["f", "g"]),
                "grad_f": ca.Function("nlp_grad_f", [xs, p], [f_sx, ca.gradient(f_sx, xs)],
                                      ["x", "p"], ["f", "grad_f_x"]),
                "jac_g": ca.Function("nlp_jac_g", [xs, p], [g_sx, J], ["x", "p"],
                                     ["g", "jac_g_x"]),
                "hess_lag": ca.Function("nlp_hess_l", [xs, p, lf, lg], [ca.triu(H)],
                                        ["x", "p", "lam_f", "lam_g"],
                                        ["triu_hess_gamma_x_x"])}

    def _hessian_of_lagrangian(self, X, objective):
        """Exact Hessian of the Lagrangian, the eigenpair block in closed form.

        With W, Z the symmetric multiplier matrices of ΦᵀKsΦ = diag(μ) and ΦᵀMsΦ = I (upper
        triangles), that block contributes tr(WΦᵀKsΦ) + tr(ZΦᵀMsΦ): its Hessian in vec(Φ) is
        2(W ⊗ Ks + Z ⊗ Ms), its cross term with the design v is ∂vec(2KsΦW)/∂v, and the v–v
        term exists only when geometry makes Ks nonlinear. Automatic differentiation of this
        dense block is the build cost methods.md warns of; the rest (response and static
        blocks, objective) is differentiated by CasADi, on scalar (SX) expressions so that its
        sparsity is exact.
        """
        ca, n = self.ca, self.n
        N, m = X.shape[0], int(self.lbg.size)
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", m)
        ek, em = self._g_index["eig_k"], self._g_index["eig_m"]
        rest = 0
        for part, (name, sl) in zip(self._g_parts, self._g_index.items(), strict=True):
            if name not in ("eig_k", "eig_m"):
                rest = rest + ca.dot(lam_g[sl], part)
        lagrangian_rest = ca.Function("l_rest", [X, lam_f, lam_g],
                                      [lam_f * objective + rest]).expand()
        ks_of = ca.Function("ks", [X], [self._Ks]).expand()
        xs, lf, lg = ca.SX.sym("x", N), ca.SX.sym("lam_f"), ca.SX.sym("lam_g", m)
        H = ca.hessian(lagrangian_rest(xs, lf, lg), xs)[0]
        nv = self._blocks["phi"].start  # rates and geometry come first
        v, Phi = xs[:nv], ca.reshape(xs[nv: nv + n * n], n, n)
        Ks = ks_of(xs)
        W, Z = self._sym_from_triu(lg[ek]), self._sym_from_triu(lg[em])
        Ms = getattr(self, "_Ms_sparse", ca.DM(self.Ms))
        hpp = 2 * (ca.kron(W, Ks) + ca.kron(Z, Ms))
        hpv = ca.jacobian(ca.vec(2 * Ks @ Phi @ W), v)
        hvv = (ca.hessian(ca.trace(W @ Phi.T @ Ks @ Phi), v)[0] if self.dp.geometry
               else ca.SX(nv, nv))
        tail = N - nv - n * n
        H_eig = ca.blockcat([[hvv, hpv.T, ca.SX(nv, tail)],
                             [hpv, hpp, ca.SX(n * n, tail)],
                             [ca.SX(tail, nv), ca.SX(tail, n * n), ca.SX(tail, tail)]])
        return ca.Function("nlp_hess_l", [xs, ca.SX.sym("p", 0), lf, lg], [ca.triu(H + H_eig)],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])

    def _scalar_jacobian(self, X, G):
        """Constraint Jacobian on scalar (SX) expressions, the eigenpair rows in closed form.

        Row (i, j) of ΦᵀAΦ (A = Ks or Ms, i ≤ j) has ∂/∂Φ[:, i] = (AΦ)[:, j] and
        ∂/∂Φ[:, j] = (AΦ)[:, i] (twice that on the diagonal), −1 on μ_i for Ks when i = j, and
        (for Ks) ∂/∂v by forward differentiation in the few design variables v. The other
        rows are differentiated by CasADi.
        """
        ca, n = self.ca, self.n
        N = X.shape[0]
        g_of = ca.Function("g_all", [X], [G]).expand()
        ks_of = ca.Function("ks", [X], [self._Ks]).expand()
        xs = ca.SX.sym("x", N)
        gs = g_of(xs)
        phi0, mu0 = self._blocks["phi"].start, self._blocks["mu"].start
        nv = phi0  # rates and geometry come first
        Phi = ca.reshape(xs[phi0: phi0 + n * n], n, n)
        Ks = ks_of(xs)
        Ms = getattr(self, "_Ms_sparse", ca.DM(self.Ms))
        ek, em = self._g_index["eig_k"], self._g_index["eig_m"]
        assert ek.start == 0 and em.start == ek.stop  # the eigen rows come first
        rest = ca.jacobian(gs[em.stop:], xs)
        jk = self._eig_jacobian(Phi, Ks, N, phi0, mu0, xs[:nv])
        jm = self._eig_jacobian(Phi, Ms, N, phi0, None, None)
        return ca.Function("nlp_jac_g", [xs, ca.SX.sym("p", 0)],
                           [gs, ca.vertcat(jk, jm, rest)], ["x", "p"], ["g", "jac_g_x"])

    def _eig_jacobian(self, Phi, A, N, phi0, mu0, v):
        """Rows of vec_triu(ΦᵀAΦ) (− diag μ when mu0 is given); see _scalar_jacobian."""
        ca, n = self.ca, self.n
        i_idx, j_idx = np.triu_indices(n)
        m = len(i_idx)
        a = np.arange(n)
        r_all, c_all, v_all, f_all = [], [], [], []
        for r, (i, j) in enumerate(zip(i_idx, j_idx, strict=True)):
            if i == j:
                r_all.append(np.full(n, r)), c_all.append(phi0 + a + n * i)
                v_all.append(a + n * i), f_all.append(np.full(n, 2.0))
            else:
                r_all += [np.full(n, r), np.full(n, r)]
                c_all += [phi0 + a + n * i, phi0 + a + n * j]
                v_all += [a + n * j, a + n * i]
                f_all += [np.ones(n), np.ones(n)]
        rows, cols = np.concatenate(r_all), np.concatenate(c_all)
        src, fac = np.concatenate(v_all), np.concatenate(f_all)
        order = np.lexsort((rows, cols))  # column-major (CCS) order
        sp = ca.Sparsity.triplet(m, N, rows[order].tolist(), cols[order].tolist())
        AP = ca.vec(A @ Phi)  # (AΦ)[a, c] at a + n·c
        J = ca.SX(sp, AP[src[order].tolist()] * ca.DM(fac[order]))
        if mu0 is not None:
            diag = [r for r, (i, j) in enumerate(zip(i_idx, j_idx, strict=True)) if i == j]
            J = J - ca.SX(ca.Sparsity.triplet(m, N, diag, (mu0 + np.arange(n)).tolist()),
                          ca.DM.ones(n))
        if v is not None and v.shape[0]:
            flat = (i_idx + n * j_idx).tolist()  # (i, j) of ΦᵀKsΦ in column-major order
            Jv = ca.jacobian(ca.vec(Phi.T @ A @ Phi)[flat], v)
            J = J + ca.horzcat(Jv, ca.SX(m, N - v.shape[0]))
        return J

    def _sym_from_triu(self, v):
        """Symmetric W with Σ_{i≤j} v_ij E_ij = tr(W E) for symmetric E (off-diagonals halved)."""
        ca, n = self.ca, self.n
        iu = np.triu_indices(n)
        entries = []
        for idx, (i, j) in enumerate(zip(*iu, strict=True)):
            if i == j:
                entries.append((i * n + i, idx, 1.0))
            else:
                entries += [(j * n + i, idx, 0.5), (i * n + j, idx, 0.5)]
        entries.sort(key=lambda t: (t[1], t[0]))  # column-major order of the sparse matrix
        rows, cols, vals = zip(*entries, strict=True)
        P = ca.DM(ca.Sparsity.triplet(n * n, len(iu[0]), list(rows), list(cols)), list(vals))
        return ca.reshape(ca.mtimes(P, v), n, n)  # works on SX and MX alike

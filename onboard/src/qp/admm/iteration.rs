//! The ADMM's kernels: one iteration (the x-system's right side, the
//! cached solve, relaxation, projection and dual update in one pass over
//! the rows), the residual check, and the f32 products they need. All of
//! it is f32 on the workspace's fixed arrays.

use super::cache::Cache;
use super::workspace::{AdmmWorkspace, Residuals};

/// The Euclidean projection onto Q⁴ = {(t, u) : ‖u‖ ≤ t}. Inside (or in
/// the polar cone) it decides on squares: the Cortex-M4F has no hardware
/// square root reachable from safe no_std Rust, and `libm::sqrtf` is ~100
/// instructions, so only a block on the cone's boundary side pays for it.
#[inline]
pub(super) fn project_soc(v: [f32; 4]) -> [f32; 4] {
    let n2 = v[1] * v[1] + v[2] * v[2] + v[3] * v[3];
    let t2 = v[0] * v[0];
    if n2 <= t2 {
        return if v[0] >= 0.0 { v } else { [0.0; 4] };
    }
    let n = libm::sqrtf(n2);
    let k = 0.5 * (v[0] + n);
    let f = k / n;
    [k, f * v[1], f * v[2], f * v[3]]
}

/// max(a, b) for non-NaN b, as a compare: `f32::max` is a library call on
/// the M4F (NaN handling). NaNs are caught separately (`Residuals`).
#[inline(always)]
fn fmax(a: f32, b: f32) -> f32 {
    if b > a {
        b
    } else {
        a
    }
}

/// max(v, 0) as a compare (0 for a NaN, as `f32::max`).
#[inline(always)]
pub(super) fn pos(v: f32) -> f32 {
    if v > 0.0 {
        v
    } else {
        0.0
    }
}

/// One ADMM iteration: the x-system's right side, the cached solve, then
/// one pass over the rows that relaxes, projects and updates the duals.
pub(super) fn iteration(c: &Cache, ws: &mut AdmmWorkspace, alpha: f32, sigma: f32) {
    let lay = c.lay;
    let n = lay.n_var;
    let m = c.n_prow();
    for i in 0..n {
        ws.xt[i] = sigma * ws.x[i] - c.q[i];
    }
    // Bound rows s = −1 + x_slack: a = −1, b = −1.
    let rb = c.rho_bound;
    for j in 0..lay.n_slack {
        let v = rb * (-1.0 - ws.s_bound[j]) + ws.y_bound[j];
        ws.xt[lay.n_pos + j] -= v;
    }
    let rp = c.rho_prow;
    for r in 0..m {
        let v = rp * (c.prow_b[r] - ws.s_prow[r]) + ws.y_prow[r];
        let col = usize::from(c.prow_col[r]);
        let [a0, a1] = c.prow_a[r];
        ws.xt[col] += a0 * v;
        ws.xt[col + 1] += a1 * v;
    }
    for j in 0..lay.n_slack {
        let st = c.stencil(j);
        let (b, s, y) = (&c.soc_b[j], &ws.s_soc[j], &ws.y_soc[j]);
        let v: [f32; 4] = core::array::from_fn(|i| st.rho * (b[i] - s[i]) + y[i]);
        st.add_at(&v, &mut ws.xt);
    }
    c.solve(&mut ws.xt);

    let beta = 1.0 - alpha;
    let inv_rb = 1.0 / rb;
    for j in 0..lay.n_slack {
        let st_ = -1.0 + ws.xt[lay.n_pos + j];
        let sh = alpha * st_ + beta * ws.s_bound[j];
        let v = sh + ws.y_bound[j] * inv_rb;
        let s = pos(v);
        ws.s_bound[j] = s;
        ws.y_bound[j] = rb * (v - s);
    }
    let inv_rp = 1.0 / rp;
    for r in 0..m {
        let col = usize::from(c.prow_col[r]);
        let [a0, a1] = c.prow_a[r];
        let st_ = c.prow_b[r] - (a0 * ws.xt[col] + a1 * ws.xt[col + 1]);
        let sh = alpha * st_ + beta * ws.s_prow[r];
        let v = sh + ws.y_prow[r] * inv_rp;
        let s = pos(v);
        ws.s_prow[r] = s;
        ws.y_prow[r] = rp * (v - s);
    }
    for j in 0..lay.n_slack {
        let st = c.stencil(j);
        let ax = st.a_mul(&ws.xt);
        let b = c.soc_b[j];
        let inv = 1.0 / st.rho;
        let (s0, y0) = (ws.s_soc[j], ws.y_soc[j]);
        let v: [f32; 4] = core::array::from_fn(|i| {
            let sh = alpha * (b[i] - ax[i]) + beta * s0[i];
            sh + y0[i] * inv
        });
        let s = project_soc(v);
        ws.s_soc[j] = s;
        ws.y_soc[j] = core::array::from_fn(|i| st.rho * (v[i] - s[i]));
    }
    for i in 0..n {
        ws.x[i] = alpha * ws.xt[i] + beta * ws.x[i];
    }
}

/// Primal residual ‖Ax + s − b‖∞, dual residual ‖Px + q − Aᵀy‖∞ with their
/// scales, and the hard rows' largest untightened violation.
pub(super) fn residuals(c: &Cache, ws: &mut AdmmWorkspace, margin: f32) -> Residuals {
    let lay = c.lay;
    let n = lay.n_var;
    let x = &ws.x;
    let mut r = Residuals {
        hard: f32::NEG_INFINITY,
        ..Residuals::default()
    };
    let (mut n_ax, mut n_s, mut n_b) = (0.0f32, 0.0f32, 0.0f32);
    // Plain sums of every residual entry: a NaN or an overflow anywhere
    // makes them non-finite (the maxima skip NaNs).
    let mut sum = 0.0f32;
    let mut row = |ax: f32, s: f32, b: f32| {
        let e = ax + s - b;
        sum += e;
        r.primal = fmax(r.primal, e.abs());
        n_ax = fmax(n_ax, ax.abs());
        n_s = fmax(n_s, s.abs());
        n_b = fmax(n_b, b.abs());
    };
    // Aᵀy into xt (free until the next iteration).
    ws.xt[..n].fill(0.0);
    for j in 0..lay.n_slack {
        let k = lay.n_pos + j;
        row(-x[k], ws.s_bound[j], -1.0);
        ws.xt[k] -= ws.y_bound[j];
    }
    let mut hard = f32::NEG_INFINITY;
    for i in 0..c.n_prow() {
        let col = usize::from(c.prow_col[i]);
        let [a0, a1] = c.prow_a[i];
        let ax = a0 * x[col] + a1 * x[col + 1];
        row(ax, ws.s_prow[i], c.prow_b[i]);
        hard = fmax(hard, ax - c.prow_b[i] - margin);
        let y = ws.y_prow[i];
        ws.xt[col] += a0 * y;
        ws.xt[col + 1] += a1 * y;
    }
    for j in 0..lay.n_slack {
        let st = c.stencil(j);
        let ax = st.a_mul(x);
        let (s, b) = (ws.s_soc[j], c.soc_b[j]);
        for i in 0..4 {
            row(ax[i], s[i], b[i]);
        }
        st.add_at(&ws.y_soc[j], &mut ws.xt);
    }
    r.primal_scale = fmax(fmax(n_ax, n_s), n_b);
    r.hard = hard;
    p_mul(c, x, &mut ws.work);
    let (mut n_px, mut n_aty, mut n_q, mut dual) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
    for i in 0..n {
        let (px, aty, q) = (ws.work[i], ws.xt[i], c.q[i]);
        let e = px + q - aty;
        sum += e;
        dual = fmax(dual, e.abs());
        n_px = fmax(n_px, px.abs());
        n_aty = fmax(n_aty, aty.abs());
        n_q = fmax(n_q, q.abs());
    }
    r.dual = if sum.is_finite() { dual } else { f32::NAN };
    r.dual_scale = fmax(fmax(n_px, n_aty), n_q);
    r
}

/// out = P·v (positions; P is 2λ_o·I + 2λ_as·Σ aaᵀ over the second
/// differences, as `problem::p_mul`).
fn p_mul(c: &Cache, v: &[f32], out: &mut [f32]) {
    let lay = c.lay;
    out[..lay.n_var].fill(0.0);
    for i in 0..lay.n_pos {
        out[i] = c.two_track * v[i];
    }
    let n = lay.n_waypoints;
    for k in 0..2 {
        let at = |w: usize| if w == 0 { 0.0 } else { v[lay.pos(w, k)] };
        for w in 1..n - 1 {
            let dd = c.two_smooth * (at(w + 1) - 2.0 * at(w) + at(w - 1));
            out[lay.pos(w + 1, k)] += dd;
            out[lay.pos(w, k)] -= 2.0 * dd;
            if w >= 2 {
                out[lay.pos(w - 1, k)] += dd;
            }
        }
    }
}

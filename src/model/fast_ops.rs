//! The plain-f32 kernels of the frozen-weight prior path ([`super::fast`]): strided matmuls on the
//! `gemm` crate (split into fixed column blocks run with rayon), and fused elementwise passes
//! (bias + GELU with its derivative, bias + residual + layer norm and its backward, softmax).
//!
//! Every kernel's result is independent of the rayon thread count: work is split into blocks
//! that depend only on the shapes, and every block is computed the same way whichever thread
//! runs it. The elementwise kernels avoid `mul_add` (no FMA contraction), so the AVX2 build of a
//! kernel gives the same bits as the generic one.

/// A read-only strided matrix view: element `(r, c)` is `ptr[off + r·rs + c·cs]`.
#[derive(Clone, Copy)]
pub(crate) struct View<'a> {
    /// The backing slice.
    pub data: &'a [f32],
    /// Offset of element (0, 0).
    pub off: usize,
    /// Row stride.
    pub rs: usize,
    /// Column stride.
    pub cs: usize,
}

impl<'a> View<'a> {
    /// A dense row-major `[rows, cols]` matrix.
    pub fn rows(data: &'a [f32], cols: usize) -> Self {
        Self {
            data,
            off: 0,
            rs: cols,
            cs: 1,
        }
    }

    /// The transpose of this view (no copy).
    pub fn t(self) -> Self {
        Self {
            rs: self.cs,
            cs: self.rs,
            ..self
        }
    }

    /// The view starting `rows` rows and `cols` columns further.
    pub fn at(self, rows: usize, cols: usize) -> Self {
        Self {
            off: self.off + rows * self.rs + cols * self.cs,
            ..self
        }
    }

    /// The largest index touched by an `m × n` block, checked against the slice.
    fn check(&self, m: usize, n: usize) {
        if m > 0 && n > 0 {
            let last = self.off + (m - 1) * self.rs + (n - 1) * self.cs;
            assert!(last < self.data.len(), "matrix view out of bounds");
        }
    }
}

/// A mutable f32 buffer that rayon tasks writing disjoint elements of it may share.
#[derive(Clone, Copy)]
pub(crate) struct Dst {
    ptr: *mut f32,
    len: usize,
}
// SAFETY: the tasks that share a `Dst` write disjoint elements (see the users of
// [`matmul_into`]), and the buffer outlives them.
unsafe impl Send for Dst {}
unsafe impl Sync for Dst {}

impl Dst {
    /// The whole of `buf`.
    pub fn of(buf: &mut [f32]) -> Self {
        Self {
            ptr: buf.as_mut_ptr(),
            len: buf.len(),
        }
    }

    /// The pointer to element `i` (not checked; a method so closures capture the whole `Dst`).
    fn at(&self, i: usize) -> *mut f32 {
        self.ptr.wrapping_add(i)
    }
}

/// Multiply-add work (m·n·k) above which a matmul is split into two column blocks.
const SPLIT_WORK: usize = 1 << 18;

/// `c[m×n] = scale · a[m×k] · b[k×n]` (or `c += …` with `accumulate`), `c` strided with row
/// stride `c_rs` and unit column stride starting at `c_off`.
///
/// Large products are split at a fixed column (a function of `n` only) into two blocks run with
/// `rayon::join`, so the bits do not depend on the thread count.
///
/// # Panics
/// If a view or `c` is too short for the shapes.
#[allow(clippy::too_many_arguments)]
pub(crate) fn matmul(
    c: &mut [f32],
    c_off: usize,
    c_rs: usize,
    a: View<'_>,
    b: View<'_>,
    m: usize,
    k: usize,
    n: usize,
    scale: f32,
    accumulate: bool,
) {
    // SAFETY: `c` is borrowed uniquely for the call.
    unsafe { matmul_into(Dst::of(c), c_off, c_rs, a, b, m, k, n, scale, accumulate) }
}

/// [`matmul`] into a shared buffer.
///
/// # Safety
/// No other thread may touch the `m × n` block of `c` written here during the call, and `c`
/// must be live.
///
/// # Panics
/// If a view or `c` is too short for the shapes.
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn matmul_into(
    c: Dst,
    c_off: usize,
    c_rs: usize,
    a: View<'_>,
    b: View<'_>,
    m: usize,
    k: usize,
    n: usize,
    scale: f32,
    accumulate: bool,
) {
    if m == 0 || n == 0 {
        return;
    }
    a.check(m, k);
    b.check(k, n);
    assert!(
        c_off + (m - 1) * c_rs + n <= c.len,
        "matmul output out of bounds"
    );
    let block = |j0: usize, j1: usize| {
        if k == 0 {
            if !accumulate {
                for r in 0..m {
                    for j in j0..j1 {
                        // SAFETY: in bounds (checked above); this block owns these elements.
                        unsafe { *c.at(c_off + r * c_rs + j) = 0.0 };
                    }
                }
            }
            return;
        }
        // SAFETY: bounds checked above; blocks write disjoint column ranges of `c`.
        unsafe {
            gemm::gemm(
                m,
                j1 - j0,
                k,
                c.at(c_off + j0),
                1,
                c_rs as isize,
                accumulate,
                a.data.as_ptr().add(a.off),
                a.cs as isize,
                a.rs as isize,
                b.data.as_ptr().add(b.off + j0 * b.cs),
                b.cs as isize,
                b.rs as isize,
                1.0,
                scale,
                false,
                false,
                false,
                gemm::Parallelism::None,
            );
        }
    };
    if m * n * k >= SPLIT_WORK && n >= 32 {
        let mid = (n / 2).div_ceil(16) * 16;
        rayon::join(|| block(0, mid), || block(mid, n));
    } else {
        block(0, n);
    }
}

/// Runs `f` with AVX2+FMA enabled where the CPU has them (the same code, auto-vectorised wider).
macro_rules! simd_dispatch {
    ($generic:ident, $wide:ident, ($($arg:ident: $ty:ty),*)) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        fn $wide($($arg: $ty),*) {
            $generic($($arg),*)
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: the features were detected at run time.
            unsafe { $wide($($arg),*) };
            return;
        }
        $generic($($arg),*);
    };
}

/// e^x for x ≤ 0 (Cephes `expf`: range reduction by ln 2, degree-6 polynomial; relative error
/// ≈ 1e-7; arguments below −87 are clamped to −87, e^−87 ≈ 1.6e−38).
#[inline(always)]
pub(crate) fn exp_neg(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    let x = x.max(-87.0);
    let n = (x * LOG2E + 0.5).floor();
    let r = x - n * 0.693_359_4 - n * -2.121_944_4e-4;
    let mut p = 1.987_569_1e-4;
    p = p * r + 1.398_199_9e-3;
    p = p * r + 8.333_452e-3;
    p = p * r + 4.166_579_6e-2;
    p = p * r + 1.666_666_5e-1;
    p = p * r + 5e-1;
    let y = p * r * r + r + 1.0;
    y * f32::from_bits(((n as i32 + 127) << 23) as u32)
}

/// GELU (erf form) and its derivative at `x`: `(x Φ(x), Φ(x) + x φ(x))`. Φ uses Abramowitz &
/// Stegun 7.1.26 for erfc (absolute error ≤ 1.5e-7), evaluated on |x| so that the left tail keeps
/// its relative accuracy; φ shares the same exponential.
#[inline(always)]
pub(crate) fn gelu_and_grad(x: f32) -> (f32, f32) {
    const INV_SQRT2: f32 = std::f32::consts::FRAC_1_SQRT_2;
    const INV_SQRT_2PI: f32 = 0.398_942_3;
    let u = (x * INV_SQRT2).abs();
    let t = 1.0 / (1.0 + 0.327_591_1 * u);
    let poly = t
        * (0.254_829_6
            + t * (-0.284_496_74 + t * (1.421_413_7 + t * (-1.453_152 + t * 1.061_405_4))));
    let e = exp_neg(-u * u);
    let half_erfc = 0.5 * poly * e;
    let cdf = if x >= 0.0 { 1.0 - half_erfc } else { half_erfc };
    (x * cdf, cdf + x * e * INV_SQRT_2PI)
}

fn bias_gelu_generic(h: &mut [f32], grad: &mut [f32], bias: &[f32]) {
    let n = bias.len();
    for (row, grow) in h.chunks_exact_mut(n).zip(grad.chunks_exact_mut(n)) {
        for ((v, g), b) in row.iter_mut().zip(grow.iter_mut()).zip(bias) {
            let (y, dy) = gelu_and_grad(*v + b);
            *v = y;
            *g = dy;
        }
    }
}

/// In place over rows of `h` `[rows, n]`: `h ← gelu(h + bias)`, `grad ← gelu'(h + bias)`.
pub(crate) fn bias_gelu(h: &mut [f32], grad: &mut [f32], bias: &[f32]) {
    simd_dispatch!(bias_gelu_generic, bias_gelu_wide, (h: &mut [f32], grad: &mut [f32], bias: &[f32]));
}

fn mul_generic(x: &mut [f32], y: &[f32]) {
    for (a, b) in x.iter_mut().zip(y) {
        *a *= b;
    }
}

/// `x ← x ⊙ y` elementwise.
pub(crate) fn mul_in_place(x: &mut [f32], y: &[f32]) {
    simd_dispatch!(mul_generic, mul_wide, (x: &mut [f32], y: &[f32]));
}

/// Layer norm ε (burn's default, which the prior's encoder uses).
pub(crate) const LN_EPS: f32 = 1e-5;

/// Row-wise layer norm of `u + bias` `[rows, d]`: writes the normalised `xhat`, `rstd` `[rows]`
/// and `y = γ ⊙ x̂ + β` (biased variance, as burn).
pub(crate) fn layer_norm(
    u: &[f32],
    bias: &[f32],
    gamma: &[f32],
    beta: &[f32],
    xhat: &mut [f32],
    rstd: &mut [f32],
    y: &mut [f32],
) {
    let d = gamma.len();
    for (r, ((urow, xrow), yrow)) in u
        .chunks_exact(d)
        .zip(xhat.chunks_exact_mut(d))
        .zip(y.chunks_exact_mut(d))
        .enumerate()
    {
        let mut sum = 0.0f32;
        for (x, (a, b)) in xrow.iter_mut().zip(urow.iter().zip(bias)) {
            *x = a + b;
            sum += *x;
        }
        let mean = sum / d as f32;
        let mut var = 0.0f32;
        for x in xrow.iter_mut() {
            *x -= mean;
            var += *x * *x;
        }
        let rs = 1.0 / (var / d as f32 + LN_EPS).sqrt();
        rstd[r] = rs;
        for ((x, o), (g, b)) in xrow
            .iter_mut()
            .zip(yrow.iter_mut())
            .zip(gamma.iter().zip(beta))
        {
            *x *= rs;
            *o = *x * g + b;
        }
    }
}

/// The input cotangent of [`layer_norm`]: `dx = rstd · (ĝ − mean(ĝ) − x̂ · mean(ĝ ⊙ x̂))` with
/// `ĝ = dy ⊙ γ`, row-wise over `[rows, d]`.
pub(crate) fn layer_norm_backward(
    dy: &[f32],
    xhat: &[f32],
    rstd: &[f32],
    gamma: &[f32],
    dx: &mut [f32],
) {
    let d = gamma.len();
    for (r, ((dyrow, xrow), dxrow)) in dy
        .chunks_exact(d)
        .zip(xhat.chunks_exact(d))
        .zip(dx.chunks_exact_mut(d))
        .enumerate()
    {
        let (mut s1, mut s2) = (0.0f32, 0.0f32);
        for ((o, g), (dyv, xv)) in dxrow.iter_mut().zip(gamma).zip(dyrow.iter().zip(xrow)) {
            *o = dyv * g;
            s1 += *o;
            s2 += *o * xv;
        }
        let (m1, m2) = (s1 / d as f32, s2 / d as f32);
        let rs = rstd[r];
        for (o, xv) in dxrow.iter_mut().zip(xrow) {
            *o = rs * (*o - m1 - xv * m2);
        }
    }
}

fn softmax_generic(p: &mut [f32], n: usize) {
    for row in p.chunks_exact_mut(n) {
        let max = row.iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v));
        let mut sum = 0.0f32;
        for v in row.iter_mut() {
            *v = exp_neg(*v - max);
            sum += *v;
        }
        let inv = 1.0 / sum;
        for v in row.iter_mut() {
            *v *= inv;
        }
    }
}

/// Row-wise softmax in place over `[rows, n]`.
pub(crate) fn softmax_rows(p: &mut [f32], n: usize) {
    simd_dispatch!(softmax_generic, softmax_wide, (p: &mut [f32], n: usize));
}

fn softmax_backward_generic(dp: &mut [f32], p: &[f32], n: usize) {
    for (drow, prow) in dp.chunks_exact_mut(n).zip(p.chunks_exact(n)) {
        let dot: f32 = drow.iter().zip(prow).map(|(a, b)| a * b).sum();
        for (dv, pv) in drow.iter_mut().zip(prow) {
            *dv = pv * (*dv - dot);
        }
    }
}

/// The score cotangent of a row-wise softmax, in place: `ds = p ⊙ (dp − Σ dp ⊙ p)`.
pub(crate) fn softmax_backward(dp: &mut [f32], p: &[f32], n: usize) {
    simd_dispatch!(softmax_backward_generic, softmax_backward_wide, (dp: &mut [f32], p: &[f32], n: usize));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_and_gelu_match_the_reference_functions() {
        for i in 0..=2000 {
            let x = -20.0 + i as f32 * 0.01;
            if x <= 0.0 {
                let (a, b) = (exp_neg(x), x.exp());
                assert!((a - b).abs() <= 3e-7 * b, "exp({x}): {a} vs {b}");
            }
            let xf = x as f64 * 0.5;
            let cdf = 0.5 * (1.0 + libm_erf(xf / std::f64::consts::SQRT_2));
            let pdf = (-0.5 * xf * xf).exp() / (2.0 * std::f64::consts::PI).sqrt();
            let (g, dg) = gelu_and_grad(xf as f32);
            assert!((g as f64 - xf * cdf).abs() < 2e-6, "gelu({xf})");
            assert!((dg as f64 - (cdf + xf * pdf)).abs() < 2e-6, "gelu'({xf})");
        }
        assert!(exp_neg(-200.0) >= 0.0 && exp_neg(-200.0) < 1e-37);
    }

    /// erf by its Maclaurin series / continued fraction, in f64 (test reference).
    fn libm_erf(x: f64) -> f64 {
        if x.abs() < 3.0 {
            // Σ (−1)^n x^(2n+1) / (n! (2n+1)) · 2/√π
            let (mut term, mut sum) = (x, x);
            for n in 1..200 {
                term *= -x * x / n as f64;
                sum += term / (2 * n + 1) as f64;
            }
            sum * 2.0 / std::f64::consts::PI.sqrt()
        } else {
            // erfc continued fraction (Lentz), accurate for |x| ≥ 3.
            let z = x.abs();
            let mut f = z;
            for k in (1..60).rev() {
                f = z + (k as f64 / 2.0) / f;
            }
            let erfc = (-z * z).exp() / (std::f64::consts::PI.sqrt() * f);
            x.signum() * (1.0 - erfc)
        }
    }

    #[test]
    fn layer_norm_backward_matches_finite_differences() {
        let d = 6;
        let u: Vec<f32> = (0..2 * d).map(|i| ((i as f32) * 0.7).sin() * 2.0).collect();
        let bias: Vec<f32> = (0..d).map(|i| i as f32 * 0.1).collect();
        let gamma: Vec<f32> = (0..d).map(|i| 1.0 + i as f32 * 0.2).collect();
        let beta = vec![0.3; d];
        let w: Vec<f32> = (0..2 * d).map(|i| ((i as f32) * 1.3).cos()).collect();
        let loss = |u: &[f32]| -> f64 {
            let (mut xh, mut rs, mut y) = (vec![0.0; 2 * d], vec![0.0; 2], vec![0.0; 2 * d]);
            layer_norm(u, &bias, &gamma, &beta, &mut xh, &mut rs, &mut y);
            y.iter().zip(&w).map(|(a, b)| (*a * *b) as f64).sum()
        };
        let (mut xh, mut rs, mut y) = (vec![0.0; 2 * d], vec![0.0; 2], vec![0.0; 2 * d]);
        layer_norm(&u, &bias, &gamma, &beta, &mut xh, &mut rs, &mut y);
        let mut dx = vec![0.0; 2 * d];
        layer_norm_backward(&w, &xh, &rs, &gamma, &mut dx);
        for i in 0..2 * d {
            let h = 1e-2;
            let (mut p, mut m) = (u.clone(), u.clone());
            p[i] += h;
            m[i] -= h;
            let fd = (loss(&p) - loss(&m)) / (2.0 * h as f64);
            assert!((fd - dx[i] as f64).abs() < 2e-3, "{i}: {fd} vs {}", dx[i]);
        }
    }

    #[test]
    fn strided_matmul_matches_the_naive_product() {
        let (m, k, n) = (37, 70, 150);
        let a: Vec<f32> = (0..m * k).map(|i| ((i as f32) * 0.37).sin()).collect();
        // b stored transposed: [n, k].
        let bt: Vec<f32> = (0..n * k).map(|i| ((i as f32) * 0.11).cos()).collect();
        let mut c = vec![1.0f32; m * (n + 3)];
        matmul(
            &mut c,
            2,
            n + 3,
            View::rows(&a, k),
            View::rows(&bt, k).t(),
            m,
            k,
            n,
            0.5,
            true,
        );
        for r in 0..m {
            for j in 0..n {
                let want: f64 = (0..k).map(|q| (a[r * k + q] * bt[j * k + q]) as f64).sum();
                let got = c[2 + r * (n + 3) + j] as f64;
                assert!((got - 1.0 - 0.5 * want).abs() < 1e-4, "({r},{j})");
            }
        }
        assert_eq!(c[0], 1.0);
    }
}

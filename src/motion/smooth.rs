//! Smoothing baselines (SPEC §9): Savitzky–Golay and zero-phase Butterworth low-pass filtering of
//! every joint trajectory, plus the Gaussian filter used by the noise recipe.
//!
//! Every filter works on one scalar channel (`T` samples in f64, one frame apart); the scene
//! functions apply it per person, per joint, per axis (`T × J × 3` channels), and optionally to the
//! object translation (`T × 3`; object rotations are never filtered). Filtered joints no longer
//! match a person's local rotations, so [`LocalRotations`](crate::scene::LocalRotations) are
//! dropped (`None`) from the smoothed persons. All three filters reproduce scipy:
//!
//! - [`savgol_filter`] = `scipy.signal.savgol_filter(x, window, polyorder, mode="interp")`:
//!   the least-squares polynomial of degree `polyorder` over each centred window, evaluated at its
//!   centre; the first and last `window / 2` samples take the polynomial fitted to the first / last
//!   full window, evaluated at their own positions. Coefficients solve the normal equations in f64
//!   (positions scaled to `[−1, 1]` for conditioning). A sequence shorter than the window is fitted
//!   by one polynomial of degree `min(polyorder, T − 1)` (scipy refuses it).
//! - [`butterworth_filtfilt`] = `scipy.signal.filtfilt(*butter(order, cutoff / (fps / 2)), x)`:
//!   digital Butterworth design by the bilinear transform with pre-warping (analog poles
//!   `−exp(iπm / 2N)`, `m = −N+1, −N+3, …, N−1`, scaled by `4·tan(πWn/2)`, mapped by
//!   `z = (4 + s)/(4 − s)`, all zeros at `z = −1`), run as a cascade of second-order sections
//!   (one first-order section for odd orders), each with unit DC gain; filtered forward and
//!   backward with scipy's default padding: odd extension of `padlen = 3·max(len(a), len(b))
//!   = 3·(order + 1)` samples at both ends (reduced to `T − 1` for short sequences, where scipy
//!   refuses) and steady-state initial conditions (`lfilter_zi`) scaled by the first sample of each
//!   pass. Zero phase; magnitude response `|H(f)|²`.
//! - [`gaussian_filter`] = `scipy.ndimage.gaussian_filter1d(x, sigma, mode="reflect",
//!   truncate=4)`.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::graph::step::{ParamError, check_count, check_positive};
use crate::scene::Scene;

/// Highest Butterworth order accepted.
pub const MAX_BUTTERWORTH_ORDER: usize = 12;
/// Largest Savitzky–Golay window accepted (frames).
pub const MAX_SAVGOL_WINDOW: usize = 1001;
/// Largest Gaussian σ (samples) used; larger values are clamped.
pub const MAX_GAUSSIAN_SIGMA: f64 = 1000.0;

/// Errors of the smoothing filters.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum SmoothError {
    /// A parameter is out of range.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// The frame rate is not finite and positive.
    #[error("frame rate {0} must be finite and positive")]
    Rate(f64),
    /// The Butterworth cutoff is not below the Nyquist frequency.
    #[error("`cutoff-hz` = {cutoff} Hz must be below the Nyquist frequency {nyquist} Hz (fps / 2)")]
    AboveNyquist {
        /// Requested cutoff, Hz.
        cutoff: f64,
        /// Half the frame rate, Hz.
        nyquist: f64,
    },
}

fn param(key: &str, message: String) -> SmoothError {
    SmoothError::Param(ParamError::new(key, message))
}

/// Parameters of [`savgol_scene`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct SavGolParams {
    /// Window length in frames at the scene's rate, odd (default 9).
    pub window: usize,
    /// Polynomial degree, `< window` (default 3).
    pub polyorder: usize,
    /// Also smooth the object translation (default false).
    pub object: bool,
}

impl Default for SavGolParams {
    fn default() -> Self {
        Self {
            window: 9,
            polyorder: 3,
            object: false,
        }
    }
}

impl SavGolParams {
    /// Range checks: an odd `window` in `1 ..= 1001` and `polyorder < window`.
    pub fn check(&self) -> Result<(), ParamError> {
        let (window, polyorder) = (self.window, self.polyorder);
        check_count("window", window, 1..=MAX_SAVGOL_WINDOW)?;
        if window % 2 == 0 {
            return Err(ParamError::new("window", format!("{window} must be odd")));
        }
        if polyorder >= window {
            return Err(ParamError::new(
                "polyorder",
                format!("{polyorder} must be less than `window` = {window}"),
            ));
        }
        Ok(())
    }
}

/// Parameters of [`butterworth_scene`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct ButterworthParams {
    /// Filter order, `1 ..= 12` (default 4). filtfilt doubles the effective order.
    pub order: usize,
    /// Cutoff (−3 dB of one pass) in Hz, below `fps / 2` (default 6).
    pub cutoff_hz: f64,
    /// Also filter the object translation (default false).
    pub object: bool,
}

impl Default for ButterworthParams {
    fn default() -> Self {
        Self {
            order: 4,
            cutoff_hz: 6.0,
            object: false,
        }
    }
}

impl ButterworthParams {
    /// Range checks that do not need the frame rate: `order` in `1 ..= 12`, a finite positive
    /// cutoff.
    pub fn check(&self) -> Result<(), ParamError> {
        check_count("order", self.order, 1..=MAX_BUTTERWORTH_ORDER)?;
        check_positive("cutoff-hz", self.cutoff_hz)
    }
}

// ---------------------------------------------------------------------------------------------
// Savitzky–Golay

/// Solve `m · X = rhs` (`m` is `n × n`, `rhs` is `n × k`, both row-major) by Gaussian elimination
/// with partial pivoting; `None` when `m` is singular.
fn solve(mut m: Vec<Vec<f64>>, mut rhs: Vec<Vec<f64>>) -> Option<Vec<Vec<f64>>> {
    let n = m.len();
    for c in 0..n {
        let p = (c..n).max_by(|&a, &b| m[a][c].abs().total_cmp(&m[b][c].abs()))?;
        if m[p][c].is_nan() || m[p][c].abs() <= 1e-300 {
            return None;
        }
        m.swap(c, p);
        rhs.swap(c, p);
        let (pivot, pivot_rhs) = (m[c].clone(), rhs[c].clone());
        for r in c + 1..n {
            let f = m[r][c] / pivot[c];
            if f == 0.0 {
                continue;
            }
            for (x, p) in m[r][c..].iter_mut().zip(&pivot[c..]) {
                *x -= f * p;
            }
            for (x, p) in rhs[r].iter_mut().zip(&pivot_rhs) {
                *x -= f * p;
            }
        }
    }
    for c in (0..n).rev() {
        for k in 0..rhs[c].len() {
            let s: f64 = (c + 1..n).map(|j| m[c][j] * rhs[j][k]).sum();
            rhs[c][k] = (rhs[c][k] - s) / m[c][c];
        }
    }
    Some(rhs)
}

/// The `w × w` Savitzky–Golay matrix `H`: `H[p][i]` is the weight of sample `i` of a window in the
/// least-squares polynomial of degree `min(d, w − 1)`, evaluated at window position `p`. Row
/// `(w − 1) / 2` holds the usual smoothing coefficients (for odd `w`). `None` for `w = 0`.
fn savgol_matrix(w: usize, d: usize) -> Option<Vec<Vec<f64>>> {
    if w == 0 {
        return None;
    }
    let d = d.min(w - 1);
    let c = (w as f64 - 1.0) / 2.0;
    let scale = c.max(1.0);
    let x: Vec<f64> = (0..w).map(|i| (i as f64 - c) / scale).collect();
    let powers = |x: f64| -> Vec<f64> {
        let mut p = Vec::with_capacity(d + 1);
        let mut v = 1.0;
        for _ in 0..=d {
            p.push(v);
            v *= x;
        }
        p
    };
    let a: Vec<Vec<f64>> = x.iter().map(|&x| powers(x)).collect();
    // Normal equations AᵀA · X = Aᵀ, X = (AᵀA)⁻¹Aᵀ is (d+1) × w.
    let ata: Vec<Vec<f64>> = (0..=d)
        .map(|r| {
            (0..=d)
                .map(|k| a.iter().map(|row| row[r] * row[k]).sum())
                .collect()
        })
        .collect();
    let at: Vec<Vec<f64>> = (0..=d)
        .map(|r| a.iter().map(|row| row[r]).collect())
        .collect();
    let xm = solve(ata, at)?;
    Some(
        a.iter()
            .map(|ap| {
                (0..w)
                    .map(|i| (0..=d).map(|k| ap[k] * xm[k][i]).sum())
                    .collect()
            })
            .collect(),
    )
}

/// Savitzky–Golay smoothing coefficients of an odd `window` (`window` long, symmetric; applied as
/// `y_t = Σ_i c_i x_{t − window/2 + i}`), e.g. `[−3, 12, 17, 12, −3] / 35` for window 5, order 2.
pub fn savgol_coeffs(window: usize, polyorder: usize) -> Result<Vec<f64>, SmoothError> {
    SavGolParams {
        window,
        polyorder,
        object: false,
    }
    .check()?;
    let h = savgol_matrix(window, polyorder)
        .ok_or_else(|| param("window", format!("{window}: singular normal equations")))?;
    Ok(h[window / 2].clone())
}

/// Savitzky–Golay smoothing of one channel (`T` samples), scipy `mode="interp"` (module docs).
/// Output `T` long.
pub fn savgol_filter(x: &[f64], window: usize, polyorder: usize) -> Result<Vec<f64>, SmoothError> {
    SavGolParams {
        window,
        polyorder,
        object: false,
    }
    .check()?;
    let n = x.len();
    if n == 0 {
        return Ok(Vec::new());
    }
    let w = window.min(n);
    let singular = || param("window", format!("{window}: singular normal equations"));
    let h = savgol_matrix(w, polyorder).ok_or_else(singular)?;
    let dot = |row: &[f64], start: usize| -> f64 {
        row.iter()
            .zip(&x[start..start + w])
            .map(|(c, v)| c * v)
            .sum()
    };
    let half = w / 2;
    let mut y = vec![0.0; n];
    for (t, yt) in y.iter_mut().enumerate() {
        *yt = if t < half {
            dot(&h[t], 0)
        } else if t + (w - half) > n {
            // Inside the last window, at position t − (n − w).
            dot(&h[t + w - n], n - w)
        } else {
            dot(&h[half], t - half)
        };
    }
    Ok(y)
}

// ---------------------------------------------------------------------------------------------
// Butterworth

/// One second-order section in transposed direct form II: `b` numerator, `a` denominator with
/// `a[0] = 1` (a first-order section has `b[2] = a[2] = 0`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Biquad {
    /// Numerator `b0 + b1 z⁻¹ + b2 z⁻²`.
    pub b: [f64; 3],
    /// Denominator `1 + a1 z⁻¹ + a2 z⁻²`.
    pub a: [f64; 3],
}

impl Biquad {
    /// Gain at DC (z = 1).
    fn dc_gain(&self) -> f64 {
        (self.b[0] + self.b[1] + self.b[2]) / (self.a[0] + self.a[1] + self.a[2])
    }

    /// Steady-state state for a unit constant input (`scipy.signal.lfilter_zi`).
    fn zi_unit(&self) -> [f64; 2] {
        let g = self.dc_gain();
        let z2 = self.b[2] - self.a[2] * g;
        [self.b[1] - self.a[1] * g + z2, z2]
    }

    /// Polynomial degree of the section (1 or 2; 0 for a pure gain).
    fn degree(&self) -> usize {
        if self.a[2] != 0.0 || self.b[2] != 0.0 {
            2
        } else if self.a[1] != 0.0 || self.b[1] != 0.0 {
            1
        } else {
            0
        }
    }
}

/// Digital Butterworth low-pass of `order` with cutoff `cutoff_hz` at `fps` samples per second,
/// as second-order sections (module docs). Each section has unit DC gain.
pub fn butterworth_sos(order: usize, cutoff_hz: f64, fps: f64) -> Result<Vec<Biquad>, SmoothError> {
    ButterworthParams {
        order,
        cutoff_hz,
        object: false,
    }
    .check()?;
    if !(fps.is_finite() && fps > 0.0) {
        return Err(SmoothError::Rate(fps));
    }
    let nyquist = fps / 2.0;
    if cutoff_hz >= nyquist {
        return Err(SmoothError::AboveNyquist {
            cutoff: cutoff_hz,
            nyquist,
        });
    }
    let wn = cutoff_hz / nyquist;
    let warped = 4.0 * (std::f64::consts::PI * wn / 2.0).tan();
    let n = order as f64;
    // Bilinear map of the analog pole −exp(iπm/2N)·warped; returns (re, im) of z.
    let pole = |m: f64| -> (f64, f64) {
        let th = std::f64::consts::PI * m / (2.0 * n);
        let (sr, si) = (-th.cos() * warped, -th.sin() * warped);
        let den = (4.0 - sr).powi(2) + si * si;
        ((16.0 - sr * sr - si * si) / den, 8.0 * si / den)
    };
    let mut sos = Vec::with_capacity(order.div_ceil(2));
    for k in 0..order / 2 {
        let (re, im) = pole(-(n - 1.0) + 2.0 * k as f64);
        let a = [1.0, -2.0 * re, re * re + im * im];
        let g = (a[0] + a[1] + a[2]) / 4.0;
        sos.push(Biquad {
            b: [g, 2.0 * g, g],
            a,
        });
    }
    if order % 2 == 1 {
        let (re, _) = pole(0.0);
        let a = [1.0, -re, 0.0];
        let g = (a[0] + a[1]) / 2.0;
        sos.push(Biquad { b: [g, g, 0.0], a });
    }
    Ok(sos)
}

/// Transfer-function coefficients `(b, a)` of a cascade (`order + 1` each), as
/// `scipy.signal.butter(..., output="ba")`.
pub fn sos_to_ba(sos: &[Biquad]) -> (Vec<f64>, Vec<f64>) {
    let mul = |p: &[f64], q: &[f64]| -> Vec<f64> {
        let mut r = vec![0.0; p.len() + q.len() - 1];
        for (i, x) in p.iter().enumerate() {
            for (j, y) in q.iter().enumerate() {
                r[i + j] += x * y;
            }
        }
        r
    };
    let (mut b, mut a) = (vec![1.0], vec![1.0]);
    for s in sos {
        let d = s.degree();
        b = mul(&b, &s.b[..=d]);
        a = mul(&a, &s.a[..=d]);
    }
    (b, a)
}

/// Run the cascade over `x` with steady-state initial conditions for the constant input `x[0]`.
fn sosfilt_steady(sos: &[Biquad], x: &mut [f64]) {
    let Some(&x0) = x.first() else { return };
    let mut level = x0;
    for s in sos {
        let zi = s.zi_unit();
        let (mut z1, mut z2) = (zi[0] * level, zi[1] * level);
        level *= s.dc_gain();
        let ([b0, b1, b2], [_, a1, a2]) = (s.b, s.a);
        for v in x.iter_mut() {
            let xin = *v;
            let y = b0 * xin + z1;
            z1 = b1 * xin - a1 * y + z2;
            z2 = b2 * xin - a2 * y;
            *v = y;
        }
    }
}

/// Zero-phase filtering of one channel (`T` samples) by a cascade, forward then backward, with
/// scipy `filtfilt`'s default odd padding of `3·(order + 1)` samples (`T − 1` at most).
/// Sequences with `T < 2` are returned unchanged. Output `T` long.
pub fn filtfilt(sos: &[Biquad], x: &[f64]) -> Vec<f64> {
    let n = x.len();
    if n < 2 || sos.is_empty() {
        return x.to_vec();
    }
    let ntaps = 1 + sos.iter().map(Biquad::degree).sum::<usize>();
    let edge = (3 * ntaps).min(n - 1);
    let (first, last) = (x[0], x[n - 1]);
    let mut ext = Vec::with_capacity(n + 2 * edge);
    ext.extend((1..=edge).rev().map(|i| 2.0 * first - x[i]));
    ext.extend_from_slice(x);
    ext.extend((1..=edge).map(|i| 2.0 * last - x[n - 1 - i]));
    sosfilt_steady(sos, &mut ext);
    ext.reverse();
    sosfilt_steady(sos, &mut ext);
    ext.reverse();
    ext[edge..edge + n].to_vec()
}

/// Zero-phase Butterworth low-pass of one channel sampled at `fps` (module docs).
pub fn butterworth_filtfilt(
    x: &[f64],
    order: usize,
    cutoff_hz: f64,
    fps: f64,
) -> Result<Vec<f64>, SmoothError> {
    Ok(filtfilt(&butterworth_sos(order, cutoff_hz, fps)?, x))
}

// ---------------------------------------------------------------------------------------------
// Gaussian

/// Gaussian smoothing of one channel, as `scipy.ndimage.gaussian_filter1d(x, sigma,
/// mode="reflect", truncate=4)`: kernel radius `⌊4σ + 0.5⌋`, normalised weights, half-sample
/// symmetric reflection at the ends (repeated for kernels longer than the sequence). `σ` in
/// samples, clamped to [`MAX_GAUSSIAN_SIGMA`]; `σ ≤ 0` or non-finite returns `x` unchanged.
pub fn gaussian_filter(x: &[f64], sigma: f64) -> Vec<f64> {
    let n = x.len();
    if n == 0 || !(sigma.is_finite() && sigma > 0.0) {
        return x.to_vec();
    }
    let sigma = sigma.min(MAX_GAUSSIAN_SIGMA);
    let radius = (4.0 * sigma + 0.5) as usize;
    let mut w: Vec<f64> = (0..=2 * radius)
        .map(|k| {
            let d = k as f64 - radius as f64;
            (-0.5 * (d / sigma).powi(2)).exp()
        })
        .collect();
    let total: f64 = w.iter().sum();
    w.iter_mut().for_each(|v| *v /= total);
    let period = 2 * n as i64;
    let at = |i: i64| -> f64 {
        let m = i.rem_euclid(period);
        x[if m < n as i64 { m } else { period - 1 - m } as usize]
    };
    (0..n as i64)
        .map(|t| {
            w.iter()
                .enumerate()
                .map(|(k, wk)| wk * at(t + k as i64 - radius as i64))
                .sum()
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Scenes

/// Apply `f` to every person's every joint axis (and the object translation when `object`).
/// Rotations of the persons are dropped.
fn map_scene(scene: &Scene, object: bool, f: &dyn Fn(&[f64]) -> Vec<f64>) -> Scene {
    let mut out = scene.clone();
    for p in &mut out.persons {
        let (j, t) = (p.num_joints, p.frames());
        for k in 0..j {
            for axis in 0..3 {
                let ch: Vec<f64> = (0..t)
                    .map(|f| f64::from(p.joints[f * j + k][axis]))
                    .collect();
                for (f, v) in f(&ch).into_iter().enumerate() {
                    p.joints[f * j + k][axis] = v as f32;
                }
            }
        }
        p.rotations = None;
    }
    if object {
        let poses = &mut out.object.poses;
        for axis in 0..3 {
            let ch: Vec<f64> = poses
                .iter()
                .map(|p| f64::from(p.translation[axis]))
                .collect();
            for (p, v) in poses.iter_mut().zip(f(&ch)) {
                p.translation[axis] = v as f32;
            }
        }
    }
    out
}

/// Savitzky–Golay smoothing of a scene: every person's joints (`T × J × 3` channels) and, with
/// `params.object`, the object translation. Persons lose their local rotations.
pub fn savgol_scene(scene: &Scene, params: &SavGolParams) -> Result<Scene, SmoothError> {
    params.check()?;
    let (w, d) = (params.window, params.polyorder);
    // Parameters are checked, so the filter cannot fail; keep the input on a (never seen) error.
    Ok(map_scene(scene, params.object, &|x| {
        savgol_filter(x, w, d).unwrap_or_else(|_| x.to_vec())
    }))
}

/// Zero-phase Butterworth low-pass of a scene at `scene.fps`: every person's joints and, with
/// `params.object`, the object translation. Persons lose their local rotations.
pub fn butterworth_scene(scene: &Scene, params: &ButterworthParams) -> Result<Scene, SmoothError> {
    let sos = butterworth_sos(params.order, params.cutoff_hz, scene.fps)?;
    Ok(map_scene(scene, params.object, &|x| filtfilt(&sos, x)))
}

#[cfg(test)]
#[path = "smooth_tests.rs"]
mod tests;

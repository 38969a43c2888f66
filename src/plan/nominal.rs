//! The offline plan as a feedback law on the phase plane: the nominal σ̈ the path-velocity
//! controllers start from (docs/mathematics.md §6).

use super::Plan;

/// The nominal σ̈ from an offline plan, as a feedback on the phase plane `(σ, σ̇)`: it follows
/// the plan's curve `b(σ) = σ̇_nom(σ)²`.
///
/// With the step `h` and the predicted next position `σ⁺ = σ + σ̇ h` (clamped to the path end),
/// the secant `a = (b(σ⁺) − b(σ)) / (2 (σ⁺ − σ))` reproduces `b` exactly over the step. On
/// decelerating stretches (`a < 0`) the command is `λ a` with `λ = σ̇² / b(σ)`: a state below the
/// plan follows the scaled curve `λ b(σ)` down to the same stops (corners, the path end), a
/// state above it brakes harder. On accelerating stretches it is `a` minus a braking term
/// `k (σ̇² − b)/2` when above the plan. The model plan is optimistic, so the real robot is
/// usually below the plan; this never pushes it above the plan's decelerations.
#[derive(Debug, Clone)]
pub struct NominalProfile {
    s: Vec<f64>,
    b: Vec<f64>,
    a: Vec<f64>,
    a_end: Vec<f64>,
    /// Braking gain `k` \[1/m\].
    pub gain: f64,
}

impl NominalProfile {
    /// From a plan.
    pub fn new(plan: &Plan) -> Self {
        Self { s: plan.s.clone(), b: plan.b.clone(), a: plan.a.clone(), a_end: plan.a_end.clone(), gain: 20.0 }
    }

    /// Path end σ_f.
    pub fn end(&self) -> f64 {
        self.s[self.s.len() - 1]
    }

    /// Where the plan's final deceleration begins (no accelerating interval after it).
    pub fn final_deceleration(&self) -> f64 {
        let k = (0..self.a.len()).rposition(|k| self.a[k] > 0.0 || self.a_end[k] > 0.0).map_or(0, |k| k + 1);
        self.s[k.min(self.s.len() - 1)]
    }

    /// Largest |σ̈| of the plan \[m/s²\].
    pub fn max_accel(&self) -> f64 {
        self.a.iter().chain(&self.a_end).fold(0.0, |m, a| m.max(a.abs()))
    }

    /// Path start σ_0.
    pub fn start(&self) -> f64 {
        self.s[0]
    }

    /// `b(σ)`, the plan's own (linear or quadratic in `σ` per interval, as its profile class).
    pub fn b_at(&self, sigma: f64) -> f64 {
        let n = self.s.len() - 1;
        let s = sigma.clamp(self.s[0], self.s[n]);
        let k = self.s.partition_point(|&x| x <= s).saturating_sub(1).min(n - 1);
        let (xi, ds) = (s - self.s[k], self.s[k + 1] - self.s[k]);
        (self.b[k] + 2.0 * self.a[k] * xi + (self.a_end[k] - self.a[k]) * xi * xi / ds).max(0.0)
    }

    /// Nominal path speed `σ̇_nom(σ)`.
    pub fn speed_at(&self, sigma: f64) -> f64 {
        self.b_at(sigma).sqrt()
    }

    /// The nominal σ̈ at `(σ, σ̇)` for a step of `h` seconds.
    pub fn accel(&self, sigma: f64, sigma_d: f64, h: f64) -> f64 {
        let n = self.s.len() - 1;
        let end = self.s[n];
        let b0 = self.b_at(sigma);
        let v2 = sigma_d * sigma_d;
        let ahead = (sigma + sigma_d.max(1e-3) * h).min(end);
        let a = if ahead - sigma > 1e-12 {
            (self.b_at(ahead) - b0) / (2.0 * (ahead - sigma))
        } else {
            let k = self.s.partition_point(|&x| x <= sigma).saturating_sub(1).min(n - 1);
            let frac = ((sigma - self.s[k]) / (self.s[k + 1] - self.s[k])).clamp(0.0, 1.0);
            self.a[k] + (self.a_end[k] - self.a[k]) * frac
        };
        if a < 0.0 {
            let lambda = if b0 > 1e-12 { v2 / b0 } else { 1.0 };
            lambda * a
        } else {
            a - 0.5 * self.gain * (v2 - b0).max(0.0)
        }
    }
}

//! Self-collision avoidance rows (not in Eq. 3.45; safety's self-collision check of
//! Section 3.1.4 trips on the same capsules).
//!
//! For a pair of capsules on two bodies, `d` is the distance between their segments less both
//! radii, `n` the unit normal from the second segment's closest point to the first's, and
//! `J_d = nᵀ(J_p₁ − J_p₂)` with `J_pᵢ` the Jacobian of the closest point taken as fixed on its
//! body. Then `ḋ = J_d v` and `d̈ ≈ J_d q̈ + nᵀ(J̇_p₁ v − J̇_p₂ v)` (the motion of the witness
//! points and of `n` dropped, as usual for distance constraints). The row asks
//! `d̈ ≥ −kp·(d − min_distance) − kd·ḋ`: a critically damped approach that stops at
//! `min_distance`, softened by a slack costed like the joint-limit slack (exact penalty).
//! Pairs further apart than `activation` have loose rows: far from contact the closest points
//! jump along the segments, and nothing needs holding there.

use artemis_model::spatial::Vec3;
use serde::Deserialize;

/// Most capsule pairs the WBC holds apart (rows stay in the QP's pattern, loose when unused).
pub const MAX_PAIRS: usize = 6;

/// A capsule fixed on a model body: segment `a`–`b` in the body frame, inflated by `radius`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyCapsule {
    /// Model body index.
    pub body: usize,
    /// Segment start, body frame [m].
    pub a: Vec3,
    /// Segment end, body frame [m].
    pub b: Vec3,
    /// Radius [m].
    pub radius: f64,
}

/// Settings of the avoidance rows (`[self_collision]` of `wbc.toml`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Avoidance {
    /// Distance below which a pair's row acts [m]; 0 turns the rows off.
    pub activation: f64,
    /// Distance the rows hold [m] (above safety's trip margin).
    pub min_distance: f64,
    /// Stiffness of the approach [1/s²].
    pub kp: f64,
    /// Damping of the approach [1/s].
    pub kd: f64,
    /// Weight of the slack's cost `w·(s + ½·s²)`, s in m/s².
    pub slack_weight: f64,
}

impl Avoidance {
    /// Off: no row acts.
    pub const OFF: Avoidance = Avoidance {
        activation: 0.0,
        min_distance: 0.0,
        kp: 0.0,
        kd: 0.0,
        slack_weight: 1e3,
    };

    /// Checks the values; returns the first offending field's name.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("self_collision.activation", self.activation),
            ("self_collision.min_distance", self.min_distance),
            ("self_collision.kp", self.kp),
            ("self_collision.kd", self.kd),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{name} must be finite and >= 0, got {v}"));
            }
        }
        if !(self.slack_weight.is_finite() && self.slack_weight > 0.0) {
            return Err(format!(
                "self_collision.slack_weight must be finite and > 0, got {}",
                self.slack_weight
            ));
        }
        if self.activation > 0.0 && self.min_distance >= self.activation {
            return Err(format!(
                "self_collision.min_distance ({}) must be below activation ({})",
                self.min_distance, self.activation
            ));
        }
        Ok(())
    }

    /// The right-hand side `kp·(d − min_distance) + kd·ḋ` of `−d̈ ≤ …` for a pair at distance
    /// `d` closing at `−ḋ`, or `None` when the row is loose.
    pub fn bound(&self, d: f64, d_dot: f64) -> Option<f64> {
        (self.activation > 0.0 && d < self.activation)
            .then_some(self.kp * (d - self.min_distance) + self.kd * d_dot)
    }
}

/// The closest points of two segments (Ericson 5.1.9); shared with safety's self-collision check.
pub use artemis_model::spatial::closest_segment_params;

/// One pair's distance, its rate and its acceleration row, from the last model update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairState {
    /// Distance between the capsules [m] (negative: overlap depth).
    pub distance: f64,
    /// `ḋ = J_d v` [m/s].
    pub rate: f64,
    /// `nᵀ(J̇_p₁ v − J̇_p₂ v)` [m/s²].
    pub bias: f64,
}

impl Default for PairState {
    fn default() -> Self {
        PairState {
            distance: f64::INFINITY,
            rate: 0.0,
            bias: 0.0,
        }
    }
}

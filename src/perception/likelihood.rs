//! The per-pixel likelihood as a value: the sensor's depth mixture (a valid return near
//! the predicted depth, an occluder in front, an outlier anywhere in range, no return,
//! as DBOT's and b3d's pixel models do, so a hole where imagined glass stands is
//! evidence for the glass, not against it) and the Gestalt terms of the score (an
//! outline on an image edge, the colour against the support's). The GPU score
//! (`shaders/fit_score.wgsl`) receives these numbers as constants and computes the same
//! terms; its CPU twin calls the functions here. A new sensor model is a [`PixelModel`]
//! value in [`super::fit::FitParams`]; a new term is one function here and one in the
//! kernel, with its test.

use super::sensor::DepthSensor;

/// Weights of the per-pixel mixture.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelModel {
    /// The sensor.
    pub sensor: DepthSensor,
    /// Probability of an occluder in front of the predicted surface.
    pub occluded: f64,
    /// Probability of an outlier anywhere in range.
    pub outlier: f64,
    /// Probability of no return on an opaque surface (besides grazing angles).
    pub opaque_dropout: f64,
    /// Weight of an outline pixel's edge term: an outline on an image edge earns this,
    /// one 4 pixels or more from any edge loses it.
    pub outline_weight: f32,
    /// A pixel's log-likelihood ratio is clamped to plus or minus this: one pixel never
    /// decides a fit.
    pub llr_clamp: f32,
    /// A pixel's appearance term ([`crate::perception::appearance`]) is clamped to plus
    /// or minus this; 0 leaves appearance out (the ablation). As the colour
    /// figure-ground's clamp ([`crate::perception::evidence::COLOUR_LLR_CLAMP`]): one
    /// pixel's colour is weak evidence, and the light's colour and the scan's differ.
    pub appearance_clamp: f32,
}

impl Default for PixelModel {
    fn default() -> Self {
        PixelModel {
            sensor: DepthSensor::default(),
            occluded: 0.1,
            outlier: 0.01,
            opaque_dropout: 0.05,
            outline_weight: 3.0,
            llr_clamp: 8.0,
            appearance_clamp: 2.0,
        }
    }
}

/// What a hypothesis predicts at a pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelPrediction {
    /// Depth of the first surface (0: nothing there).
    pub depth: f64,
    /// Whether that surface is transparent.
    pub transparent: bool,
    /// Depth of the first opaque surface behind it (for transparent surfaces).
    pub depth_behind: f64,
}

impl PixelModel {
    /// Probability of no return where `p` is predicted.
    fn dropout(&self, p: &PixelPrediction) -> f64 {
        if p.depth <= 0.0 {
            1.0 - self.outlier
        } else if p.transparent {
            self.sensor.glass_dropout
        } else {
            self.opaque_dropout
        }
    }

    /// log P(observed | prediction) of one pixel; `observed` 0 is no return.
    pub fn log_likelihood(&self, observed: f64, p: &PixelPrediction) -> f64 {
        let drop = self.dropout(p);
        if observed <= 0.0 {
            return drop.ln();
        }
        let (lo, hi) = self.sensor.range;
        let uniform = 1.0 / (hi - lo);
        let target = if p.transparent {
            p.depth_behind
        } else {
            p.depth
        };
        if target <= 0.0 {
            return ((1.0 - drop) * uniform).ln();
        }
        let s = self.sensor.sigma(target);
        let inlier = (-0.5 * ((observed - target) / s).powi(2)).exp()
            / (s * (2.0 * std::f64::consts::PI).sqrt());
        // An occluder stands anywhere between the sensor and the predicted surface.
        let occluder = if observed < target - 3.0 * s {
            1.0 / (target - lo).max(1e-3)
        } else {
            0.0
        };
        let valid = (1.0 - self.occluded - self.outlier) * inlier
            + self.occluded * occluder
            + self.outlier * uniform;
        ((1.0 - drop) * valid).ln()
    }
}

/// The Gestalt term of one outline pixel `distance` pixels from the nearest image edge:
/// an object's outline lies on an edge of the image (`weight` on one, falling to
/// -`weight` at 4 pixels or more; half for glass, whose outline shows only as faint
/// refraction).
pub fn outline_llr(weight: f32, distance: f32, glass: bool) -> f32 {
    let e = weight * (1.0 - 0.5 * distance.min(4.0));
    if glass { 0.5 * e } else { e }
}

/// The colour term of a moving object over a pixel whose figure-against-support colour
/// ratio is `colour_llr`: glass shows the support through it about half of the time.
pub fn colour_term(colour_llr: f32, glass: bool) -> f32 {
    if glass {
        (0.5 + 0.5 * colour_llr.exp()).ln()
    } else {
        colour_llr
    }
}

/// The depth-only ablation's term: +1 where the observed depth `observed` lies within
/// 3 sigma (and 5 mm) of the predicted `predicted`, -1 elsewhere and where nothing
/// returned.
pub fn depth_agreement(sensor: &DepthSensor, observed: f64, predicted: f64) -> f32 {
    let sigma = sensor.sigma(predicted);
    if observed > 0.0 && (observed - predicted).abs() < 3.0 * sigma + 0.005 {
        1.0
    } else {
        -1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_outline_on_an_edge_earns_and_far_from_one_loses() {
        assert_eq!(outline_llr(3.0, 0.0, false), 3.0);
        assert_eq!(outline_llr(3.0, 2.0, false), 0.0);
        assert_eq!(outline_llr(3.0, 9.0, false), -3.0);
        assert_eq!(outline_llr(3.0, 0.0, true), 1.5);
    }

    #[test]
    fn glass_takes_half_the_colour_evidence_in_probability() {
        let c = 1.2f32;
        assert_eq!(colour_term(c, false), c);
        let p = 0.5 + 0.5 * c.exp();
        assert!((colour_term(c, true) - p.ln()).abs() < 1e-6);
        assert!(colour_term(-20.0, true) > -0.7);
    }

    #[test]
    fn depth_agreement_is_within_three_sigma_and_five_millimetres() {
        let s = DepthSensor::default();
        let sigma = s.sigma(1.0);
        assert_eq!(depth_agreement(&s, 1.0 + 3.0 * sigma + 0.0049, 1.0), 1.0);
        assert_eq!(depth_agreement(&s, 1.0 + 3.0 * sigma + 0.0051, 1.0), -1.0);
        assert_eq!(depth_agreement(&s, 0.0, 1.0), -1.0);
    }

    #[test]
    fn a_hole_is_evidence_for_glass_and_a_return_for_an_opaque_surface() {
        let m = PixelModel::default();
        let glass = PixelPrediction {
            depth: 0.8,
            transparent: true,
            depth_behind: 1.2,
        };
        let opaque = PixelPrediction {
            depth: 0.8,
            transparent: false,
            depth_behind: 0.8,
        };
        assert!(m.log_likelihood(0.0, &glass) > m.log_likelihood(0.0, &opaque) + 2.0);
        assert!(m.log_likelihood(0.8, &opaque) > m.log_likelihood(0.8, &glass) + 2.0);
        // An occluder in front is more likely than the surface 20 cm behind the prediction.
        assert!(m.log_likelihood(0.6, &opaque) > m.log_likelihood(1.0, &opaque));
        // Normalised over valid returns: the density integrates to 1 - dropout.
        let n = 20_000;
        let (lo, hi) = m.sensor.range;
        let dz = (hi - lo) / n as f64;
        let mass: f64 = (0..n)
            .map(|i| m.log_likelihood(lo + (i as f64 + 0.5) * dz, &opaque).exp() * dz)
            .sum();
        assert!((mass - (1.0 - m.opaque_dropout)).abs() < 0.01, "{mass}");
    }
}

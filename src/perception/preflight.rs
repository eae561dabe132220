//! The figure-ground evidence's estimate before it starts ([`crate::budget`]): its
//! time grows faster than the pixels, 43 s at 1280x960 on lavapipe against 1 s at
//! 320x240, because the region passes join labels until they hold still and a label
//! crosses a region in as many passes as the region is pixels wide: passes grow with the
//! image's side, each pass with its pixels, so the time goes as the pixels to the power
//! 1.5. A large image is measured at an eighth and a quarter of its side and the fixed
//! cost plus that power fitted to the two is extrapolated to its own size.

use super::PerceptionError;
use super::evidence::figure_ground_on_gpu;
use super::observation::Observation;
use crate::budget::{Bounds, Estimate};
use crate::perception::kernels::PerceptionKernels;
use crate::render::GpuContext;

/// Images of at most this many pixels are not measured: at 640x480 / 2 the evidence
/// takes a few seconds on lavapipe, less than a bound is worth.
pub const MEASURED_FROM_PIXELS: usize = 640 * 480 / 2;

/// The power of the pixels the evidence's time grows with (see the module's text).
pub const EVIDENCE_EXPONENT: f64 = 1.5;

/// Seconds `pixels` take by `t = a + c n^1.5` through two runs `(pixels, seconds)`, the
/// fixed part and the growth each at least 0 and the result never below the larger run.
pub fn power_law_seconds((n1, t1): (usize, f64), (n2, t2): (usize, f64), pixels: usize) -> f64 {
    let p = |n: usize| (n as f64).powf(EVIDENCE_EXPONENT);
    let c = if n2 > n1 {
        ((t2 - t1) / (p(n2) - p(n1))).max(0.0)
    } else {
        0.0
    };
    let a = (t2 - c * p(n2)).max(0.0);
    (a + c * p(pixels)).max(t2)
}

/// Refuses the evidence of `obs` when its estimate is past `bounds`; a small image, or
/// no time bound, is not measured.
pub fn check_evidence_time(
    gpu: &GpuContext,
    kernels: &PerceptionKernels,
    obs: &Observation,
    bounds: &Bounds,
) -> Result<(), PerceptionError> {
    let pixels = obs.width * obs.height;
    if !bounds.max_seconds.is_finite() || pixels <= MEASURED_FROM_PIXELS {
        return Ok(());
    }
    let quarter = obs.half().half();
    let eighth = quarter.half();
    let timed = |o: &Observation| -> Result<(usize, f64), PerceptionError> {
        let started = std::time::Instant::now();
        figure_ground_on_gpu(gpu, kernels, o)?;
        Ok((o.width * o.height, started.elapsed().as_secs_f64()))
    };
    // The first run pays for what the device sets up once.
    timed(&eighth)?;
    let (small, large) = (timed(&eighth)?, timed(&quarter)?);
    let estimate = Estimate {
        seconds: power_law_seconds(small, large, pixels),
        bytes: 0,
        basis: format!(
            "measured here at {}x{} ({:.2} s) and {}x{} ({:.2} s), extrapolated to {}x{} as a fixed cost plus the pixels to the power {EVIDENCE_EXPONENT}",
            eighth.width,
            eighth.height,
            small.1,
            quarter.width,
            quarter.height,
            large.1,
            obs.width,
            obs.height
        ),
    };
    Ok(crate::budget::check(
        "the figure-ground evidence of this image",
        &estimate,
        bounds,
    )?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fixed_cost_plus_the_power_through_two_runs_predicts_the_third() {
        let t = |n: usize| 0.03 + 2e-8 * (n as f64).powf(1.5);
        let s = power_law_seconds((4800, t(4800)), (19200, t(19200)), 307200);
        assert!((s / t(307200) - 1.0).abs() < 1e-9, "{s} vs {}", t(307200));
        // Noise that would make it shrink is held flat: never below the larger run.
        assert_eq!(power_law_seconds((4800, 1.2), (19200, 1.1), 76800), 1.1);
    }
}

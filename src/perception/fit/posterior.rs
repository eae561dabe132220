//! The class posterior: P(model | data) over a target's models from their
//! log-likelihood ratios.

/// Log-likelihood ratios are divided by this before they become probabilities: the
/// colour evidence is read from a 5 x 5 blurred image, so about 25 neighbouring pixels
/// share each measurement, and counting them as independent would be overconfident.
pub const POSTERIOR_TEMPERATURE: f64 = 25.0;

/// P(model | data) over a target's alternatives from their log-likelihood ratios at one
/// place (a uniform prior over what the class admits), best first.
pub fn class_posterior(llrs: &[(usize, f64)]) -> Vec<(usize, f64)> {
    let best = llrs
        .iter()
        .map(|x| x.1)
        .filter(|l| l.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    if !best.is_finite() {
        return Vec::new();
    }
    let w: Vec<(usize, f64)> = llrs
        .iter()
        .map(|&(c, l)| (c, ((l - best) / POSTERIOR_TEMPERATURE).exp()))
        .collect();
    let sum: f64 = w.iter().map(|x| x.1).sum();
    let mut p: Vec<(usize, f64)> = w.into_iter().map(|(c, x)| (c, x / sum)).collect();
    p.sort_by(|a, b| b.1.total_cmp(&a.1));
    p
}

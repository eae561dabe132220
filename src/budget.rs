//! Estimates of long work before it starts, and the bounds a user sets on them: a
//! 1280x960 image or a heavy model takes minutes, and the user should hear so before
//! the minutes are spent, not after.
//!
//! Time is estimated from a cost model measured on the device at hand (two timed runs
//! of the work's own unit, [`LinearCost`]) times the work planned; memory from the
//! bytes per pixel the work's buffers take. Both are estimates: the refusal says how
//! each was reached, and which flag raises the bound.

/// What a long piece of work is expected to cost.
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
    /// Expected wall-clock seconds.
    pub seconds: f64,
    /// Expected peak bytes of host and device memory.
    pub bytes: u64,
    /// How the estimate was reached, for the refusal's message.
    pub basis: String,
}

/// The bounds long work must stay within; each names the flag that raises it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    /// Most estimated seconds (infinite: no bound).
    pub max_seconds: f64,
    /// Most estimated bytes.
    pub max_bytes: u64,
}

impl Bounds {
    /// No bound at all: library callers that measured their own work.
    pub const NONE: Bounds = Bounds {
        max_seconds: f64::INFINITY,
        max_bytes: u64::MAX,
    };

    /// Whether any bound is set, i.e. whether an estimate is worth measuring.
    pub fn bounded(&self) -> bool {
        self.max_seconds.is_finite() || self.max_bytes < u64::MAX
    }
}

/// Long work refused before it started.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BudgetError {
    /// The time estimate is past `--max-seconds`.
    #[error(
        "{what} would take about {seconds:.0} s ({basis}), past --max-seconds {bound}: give a larger --max-seconds to run it anyway, or a smaller image or fewer hypotheses"
    )]
    TooLong {
        /// The work refused.
        what: String,
        /// The estimate.
        seconds: f64,
        /// How it was reached.
        basis: String,
        /// The bound.
        bound: f64,
    },
    /// The memory estimate is past `--max-memory-mib`.
    #[error(
        "{what} would need about {mib} MiB ({basis}), past --max-memory-mib {bound_mib}: give a larger --max-memory-mib to run it anyway, or a smaller image"
    )]
    TooLarge {
        /// The work refused.
        what: String,
        /// The estimate, MiB.
        mib: u64,
        /// How it was reached.
        basis: String,
        /// The bound, MiB.
        bound_mib: u64,
    },
}

const MIB: u64 = 1 << 20;

/// Refuses `what` when `estimate` is past `bounds`; memory is checked first (it fails
/// hard, time only slowly).
pub fn check(what: &str, estimate: &Estimate, bounds: &Bounds) -> Result<(), BudgetError> {
    if estimate.bytes > bounds.max_bytes {
        return Err(BudgetError::TooLarge {
            what: what.to_string(),
            mib: estimate.bytes.div_ceil(MIB),
            basis: estimate.basis.clone(),
            bound_mib: bounds.max_bytes / MIB,
        });
    }
    if estimate.seconds > bounds.max_seconds {
        return Err(BudgetError::TooLong {
            what: what.to_string(),
            seconds: estimate.seconds,
            basis: estimate.basis.clone(),
            bound: bounds.max_seconds,
        });
    }
    Ok(())
}

/// Bytes from a `--max-memory-mib` value, saturating.
pub fn mib_to_bytes(mib: u64) -> u64 {
    mib.saturating_mul(MIB)
}

/// The cost of a batch of `n` items, `fixed + per_item * n` seconds: a GPU submission
/// has a fixed price (set-up, read-back) and a price per hypothesis or ray.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearCost {
    /// Seconds every batch costs.
    pub fixed: f64,
    /// Seconds per item.
    pub per_item: f64,
}

impl LinearCost {
    /// The line through two timed batches `(items, seconds)`; where the timings are
    /// noisy enough to give a negative part, that part is 0 and the other carries the
    /// larger batch's time (an estimate is never below what was measured).
    pub fn from_runs((n1, t1): (usize, f64), (n2, t2): (usize, f64)) -> LinearCost {
        let (n1, n2) = (n1 as f64, n2 as f64);
        let per_item = if n2 > n1 { (t2 - t1) / (n2 - n1) } else { 0.0 };
        let fixed = t2 - per_item * n2;
        match (per_item >= 0.0, fixed >= 0.0) {
            (true, true) => LinearCost { fixed, per_item },
            (false, _) => LinearCost {
                fixed: t1.max(t2),
                per_item: 0.0,
            },
            (true, false) => LinearCost {
                fixed: 0.0,
                per_item: t2 / n2.max(1.0),
            },
        }
    }

    /// Seconds for the batches of `sizes`.
    pub fn seconds(&self, sizes: &[usize]) -> f64 {
        sizes
            .iter()
            .map(|&n| self.fixed + self.per_item * n as f64)
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_through_two_runs_predicts_a_third() {
        let c = LinearCost::from_runs((8, 0.5 + 8.0 * 0.01), (64, 0.5 + 64.0 * 0.01));
        assert!((c.fixed - 0.5).abs() < 1e-9 && (c.per_item - 0.01).abs() < 1e-9);
        assert!((c.seconds(&[100, 0]) - (0.5 + 1.0 + 0.5)).abs() < 1e-9);
    }

    #[test]
    fn noisy_runs_never_estimate_below_what_was_measured() {
        let slower_small = LinearCost::from_runs((8, 0.9), (64, 0.6));
        assert_eq!(slower_small.per_item, 0.0);
        assert!(slower_small.seconds(&[64]) >= 0.9);
        let through_zero = LinearCost::from_runs((8, 0.01), (64, 0.64));
        assert!(through_zero.fixed == 0.0 && (through_zero.seconds(&[64]) - 0.64).abs() < 1e-9);
    }

    #[test]
    fn the_refusal_names_the_flag_and_the_estimate() {
        let e = Estimate {
            seconds: 412.0,
            bytes: 3 * MIB,
            basis: "9800 hypotheses".into(),
        };
        let fits = Bounds {
            max_seconds: 500.0,
            max_bytes: 4 * MIB,
        };
        assert_eq!(check("perceive", &e, &fits), Ok(()));
        let slow = Bounds {
            max_seconds: 300.0,
            ..fits
        };
        let msg = check("perceive", &e, &slow).unwrap_err().to_string();
        assert!(
            msg.contains("412 s") && msg.contains("--max-seconds 300"),
            "{msg}"
        );
        let small = Bounds {
            max_bytes: 2 * MIB,
            ..fits
        };
        let msg = check("perceive", &e, &small).unwrap_err().to_string();
        assert!(
            msg.contains("3 MiB") && msg.contains("--max-memory-mib 2"),
            "{msg}"
        );
        assert!(!Bounds::NONE.bounded() && slow.bounded());
    }
}

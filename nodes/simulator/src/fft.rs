//! The lengths and plans of a run's Fourier transforms.
//!
//! A run transforms its whole period of samples many times over (the
//! track's forces, the responses, the limits) and each ride window once.
//! Two things decide what that costs: the length, because rustfft is fast
//! for lengths of small prime factors and several times slower for a length
//! with a large one; and the plan (its twiddle factors), which is worth
//! keeping when the next run has the same length.

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::sync::Arc;

use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};

/// The smallest length ≥ `n` (and ≥ 1) whose only prime factors are 2, 3,
/// 5 and 7, the radices rustfft has fast butterflies for. Above 3000 the
/// next such number is never more than 3.7 % away.
pub fn fft_friendly_length(n: usize) -> usize {
    let smooth = |mut m: usize| {
        for p in [2, 3, 5, 7] {
            while m.is_multiple_of(p) {
                m /= p;
            }
        }
        m == 1
    };
    (n.max(1)..).find(|&m| smooth(m)).unwrap_or(n)
}

/// Lengths whose plans a thread keeps, per direction. The default study's
/// continuously sampled Monte Carlo speeds (180–300 km/h) meet 54 period
/// lengths; a study over a wider range plans again now and then, and the
/// cache stays bounded.
pub const MAX_PLANNED_LENGTHS: usize = 64;

/// Plans by length, bounded by [`MAX_PLANNED_LENGTHS`] (cleared when full:
/// plans are cheap next to the runs that use them many times).
struct Plans<P: ?Sized>(BTreeMap<usize, Arc<P>>);

impl<P: ?Sized> Default for Plans<P> {
    fn default() -> Self {
        Self(BTreeMap::new())
    }
}

impl<P: ?Sized> Plans<P> {
    fn get(&mut self, n: usize, plan: impl FnOnce() -> Arc<P>) -> Arc<P> {
        if !self.0.contains_key(&n) && self.0.len() >= MAX_PLANNED_LENGTHS {
            self.0.clear();
        }
        Arc::clone(self.0.entry(n).or_insert_with(plan))
    }

    #[cfg(test)]
    fn len(&self) -> usize {
        self.0.len()
    }
}

thread_local! {
    // Each plan comes from a planner of its own: a planner that already
    // holds plans builds a new one from them, and a plan built that way can
    // round differently in the last bit, which would make a run's result
    // depend on what ran before it on the thread.
    /// A thread's inverse real FFT plans, by length ([`inverse_plan`]).
    static INVERSE_FFT_PLANS: RefCell<Plans<dyn ComplexToReal<f64>>> = RefCell::default();
    /// A thread's forward real FFT plans, by length ([`forward_plan`]).
    static FORWARD_FFT_PLANS: RefCell<Plans<dyn RealToComplex<f64>>> = RefCell::default();
}

/// The inverse real FFT of length n, planned once per thread.
pub fn inverse_plan(n: usize) -> Arc<dyn ComplexToReal<f64>> {
    INVERSE_FFT_PLANS
        .with_borrow_mut(|plans| plans.get(n, || RealFftPlanner::new().plan_fft_inverse(n)))
}

/// The forward real FFT of length n, planned once per thread.
pub fn forward_plan(n: usize) -> Arc<dyn RealToComplex<f64>> {
    FORWARD_FFT_PLANS
        .with_borrow_mut(|plans| plans.get(n, || RealFftPlanner::new().plan_fft_forward(n)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_thread_keeps_the_plans_of_a_bounded_number_of_lengths() {
        for n in 100..100 + 3 * MAX_PLANNED_LENGTHS {
            assert_eq!(inverse_plan(n).len(), n);
            assert_eq!(forward_plan(n).len(), n);
            let kept = INVERSE_FFT_PLANS.with_borrow(Plans::len)
                + FORWARD_FFT_PLANS.with_borrow(Plans::len);
            assert!(kept <= 2 * MAX_PLANNED_LENGTHS, "{kept} lengths kept");
        }
    }

    #[test]
    fn friendly_lengths_are_the_next_products_of_small_primes() {
        let smooth_by_trial = |m: usize| {
            (2..=m)
                .all(|p| !(m.is_multiple_of(p) && (2..p).all(|d| !p.is_multiple_of(d))) || p <= 7)
        };
        for n in 1..5000 {
            let m = fft_friendly_length(n);
            assert!(m >= n && smooth_by_trial(m), "{n} → {m}");
            assert!((n..m).all(|k| !smooth_by_trial(k)), "{n} → {m} skips one");
        }
        // The gap the sample rate can move by, above 3000 samples.
        let worst = (3000..200_000)
            .map(|n| fft_friendly_length(n) as f64 / n as f64 - 1.0)
            .fold(0.0, f64::max);
        assert!(worst > 0.03 && worst < 0.037, "{worst}");
    }
}

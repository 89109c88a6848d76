//! Loops over long arrays shaped for the processor's vector unit.
//!
//! * Reductions (sums, maxima, the finite check) over a signal run in
//!   [`LANES`] independent lanes: one running sum is a chain in which each
//!   addition waits for the one before, so a 4000-sample record costs 4000
//!   latencies; sixteen chains side by side cost a sixteenth of that. The
//!   lanes are combined in a fixed order, so a sum is the same for the same
//!   samples on every run, worker and host.
//! * [`on_widest_unit`] runs a loop nest compiled for the widest vector
//!   unit the processor has (AVX2 where present, found at run time), which
//!   a portable build cannot assume. Every operation stays the same IEEE
//!   operation (Rust never fuses a product and a sum on its own, and the
//!   lanes are the loop's own), so the results are bit for bit those of
//!   the portable code: a study gives the same numbers on every host.

use std::cell::Cell;

/// Independent lanes of a reduction: four AVX2 registers of four.
const LANES: usize = 16;

/// `Σ f(x)` over `signal`, lane `l` summing the samples `l, l + LANES, …`
/// of the whole chunks, the lanes then added in order, then the rest.
fn lane_sum(signal: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    struct Sum<'a, F>(&'a [f64], F);
    impl<F: Fn(f64) -> f64> Kernel for Sum<'_, F> {
        type Output = f64;
        #[inline(always)]
        fn run(self) -> f64 {
            let Self(signal, f) = self;
            let mut lanes = [0.0; LANES];
            let chunks = signal.chunks_exact(LANES);
            let rest = chunks.remainder();
            for chunk in chunks {
                for (lane, &x) in lanes.iter_mut().zip(chunk) {
                    *lane += f(x);
                }
            }
            lanes.iter().sum::<f64>() + rest.iter().map(|&x| f(x)).sum::<f64>()
        }
    }
    on_widest_unit(Sum(signal, f))
}

/// The sum of `signal`'s samples.
pub(crate) fn sum(signal: &[f64]) -> f64 {
    lane_sum(signal, |x| x)
}

/// The sum of the squares of `signal`'s samples.
pub(crate) fn sum_of_squares(signal: &[f64]) -> f64 {
    lane_sum(signal, |x| x * x)
}

/// The largest `f(x)` over `signal` and `start`, NaN ignored as
/// [`f64::max`] ignores it (a maximum does not depend on the order).
fn lane_max(signal: &[f64], start: f64, f: impl Fn(f64) -> f64) -> f64 {
    struct Max<'a, F>(&'a [f64], f64, F);
    impl<F: Fn(f64) -> f64> Kernel for Max<'_, F> {
        type Output = f64;
        #[inline(always)]
        fn run(self) -> f64 {
            let Self(signal, start, f) = self;
            let mut lanes = [start; LANES];
            let chunks = signal.chunks_exact(LANES);
            let rest = chunks.remainder();
            for chunk in chunks {
                for (lane, &x) in lanes.iter_mut().zip(chunk) {
                    *lane = lane.max(f(x));
                }
            }
            let lanes = lanes.iter().copied().fold(start, f64::max);
            rest.iter().fold(lanes, |m, &x| m.max(f(x)))
        }
    }
    on_widest_unit(Max(signal, start, f))
}

/// The largest sample of `signal`, at least `start`.
pub(crate) fn largest(signal: &[f64], start: f64) -> f64 {
    lane_max(signal, start, |x| x)
}

/// The largest `|x|` of `signal`, at least `start`.
pub(crate) fn largest_magnitude(signal: &[f64], start: f64) -> f64 {
    lane_max(signal, start, f64::abs)
}

/// Whether every sample is finite, without a branch per sample: `0·x` is
/// 0 for a finite x and NaN otherwise, and a NaN stays in its lane's sum.
pub(crate) fn all_finite(signal: &[f64]) -> bool {
    lane_sum(signal, |x| x * 0.0) == 0.0
}

/// A loop nest for [`on_widest_unit`]: its `run` must be
/// `#[inline(always)]`, so that it is compiled inside the dispatched
/// function, with that function's instruction set.
pub(crate) trait Kernel {
    /// What the loops give.
    type Output;
    /// Runs the loops.
    fn run(self) -> Self::Output;
}

/// [`Kernel`] as the dispatcher takes it.
struct Dispatched<K>(K);

impl<K: Kernel> pulp::WithSimd for Dispatched<K> {
    type Output = K::Output;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) -> Self::Output {
        self.0.run()
    }
}

thread_local! {
    /// Whether this thread runs the kernels' portable code (see
    /// [`with_portable_code`]).
    static PORTABLE: Cell<bool> = const { Cell::new(false) };
}

/// Runs `kernel` compiled for the widest vector unit of this processor
/// (the portable code under [`with_portable_code`]).
pub(crate) fn on_widest_unit<K: Kernel>(kernel: K) -> K::Output {
    if PORTABLE.get() {
        return kernel.run();
    }
    pulp::Arch::new().dispatch(Dispatched(kernel))
}

/// Runs `f` with every loop nest of the simulator in its portable code,
/// whatever vector unit the processor has: what a host without AVX2
/// runs. For checking that the results are the same bit for bit.
pub fn with_portable_code<R>(f: impl FnOnce() -> R) -> R {
    struct Restore(bool);
    impl Drop for Restore {
        fn drop(&mut self) {
            PORTABLE.set(self.0);
        }
    }
    let _restore = Restore(PORTABLE.replace(true));
    f()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Samples with a spread of sizes and signs, a length that leaves a
    /// remainder after the whole chunks.
    fn samples(len: usize) -> Vec<f64> {
        (0..len)
            .map(|i| {
                let x = i as f64;
                (x * 0.37).sin() * (1.0 + (x * 0.011).cos() * 1e3)
            })
            .collect()
    }

    #[test]
    fn sums_match_an_exact_sum_within_rounding() {
        for len in [0, 1, 15, 16, 17, 4001] {
            let x = samples(len);
            // Integers scaled by a power of two sum exactly in any order.
            let exact: Vec<f64> = x.iter().map(|v| (v * 1024.0).round() / 1024.0).collect();
            let expected: f64 = exact.iter().sum();
            assert_eq!(sum(&exact), expected, "length {len}");
            let squares: f64 = x.iter().map(|v| v * v).sum();
            let lanes = sum_of_squares(&x);
            assert!(
                (lanes - squares).abs() <= 1e-12 * squares.max(1.0),
                "length {len}"
            );
        }
    }

    #[test]
    fn maxima_match_a_running_maximum() {
        for len in [0, 1, 15, 16, 17, 4001] {
            let mut x = samples(len);
            if len > 3 {
                x[len / 2] = f64::NAN;
            }
            let running = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            assert_eq!(largest(&x, f64::NEG_INFINITY), running, "length {len}");
            let magnitude = x.iter().fold(0.0, |m: f64, v| m.max(v.abs()));
            assert_eq!(largest_magnitude(&x, 0.0), magnitude, "length {len}");
        }
    }

    #[test]
    fn the_finite_check_finds_a_non_finite_sample_anywhere() {
        let x = samples(4001);
        assert!(all_finite(&x));
        assert!(all_finite(&[]));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for at in [0, 7, 16, 3999, 4000] {
                let mut y = x.clone();
                y[at] = bad;
                assert!(!all_finite(&y), "{bad} at {at}");
            }
        }
    }

    struct Axpy<'a>(f64, &'a [f64], &'a mut [f64]);

    impl Kernel for Axpy<'_> {
        type Output = ();

        #[inline(always)]
        fn run(self) {
            for (y, &x) in self.2.iter_mut().zip(self.1) {
                *y += self.0 * x - x / 3.0;
            }
        }
    }

    #[test]
    fn a_dispatched_kernel_gives_the_portable_bits() {
        let x = samples(1001);
        let mut portable = samples(1001);
        portable.reverse();
        let mut widest = portable.clone();
        with_portable_code(|| on_widest_unit(Axpy(0.7, &x, &mut portable)));
        on_widest_unit(Axpy(0.7, &x, &mut widest));
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&widest), bits(&portable));
    }
}

//! The buffers a thread keeps from one run to the next: a study runs many
//! cases of the same size on each thread, so a run's large buffers and its
//! FFT scratch are allocated once per thread instead of once per run.

use std::cell::RefCell;

use num_complex::Complex64;

/// Most buffers a thread keeps in [`RUN_BUFFERS`]: as many as a run holds
/// at once, its 23 recorded signals (given back by
/// [`CheckedCase::run`](super::CheckedCase::run)) and
/// the solvers' own (the hybrid: its frequency part's six split rows,
/// then its curve part's two).
const MAX_KEPT_BUFFERS: usize = 32;

thread_local! {
    /// A thread's scratch for the inverse FFTs (the transforms write it
    /// before they read it, so it carries nothing from one to the next).
    pub(super) static INVERSE_FFT_SCRATCH: RefCell<Vec<Complex64>> = RefCell::default();
    /// A thread's large buffers of a run (track forces, states at the
    /// samples, recorded signals), kept for the next run: fresh ones of
    /// that size come from the system page by page.
    static RUN_BUFFERS: RefCell<Vec<Vec<f64>>> = RefCell::default();
}

/// A buffer of `len` entries for a caller that writes every one before it
/// reads it: a buffer kept by the thread if it has one, holding what its
/// last user left (zeroing megabytes that are overwritten anyway is
/// memory traffic for nothing).
pub(super) fn scratch(len: usize) -> Vec<f64> {
    let mut buffer = RUN_BUFFERS
        .with_borrow_mut(|buffers| {
            // The smallest kept buffer that holds `len`, else the largest
            // (it grows): buffers of every size are kept together.
            let fits = |b: &&Vec<f64>| b.capacity() >= len;
            let best = (buffers.iter().enumerate())
                .filter(|(_, b)| fits(b))
                .min_by_key(|(_, b)| b.capacity())
                .or_else(|| buffers.iter().enumerate().max_by_key(|(_, b)| b.capacity()))
                .map(|(i, _)| i);
            best.map(|i| buffers.swap_remove(i))
        })
        .unwrap_or_default();
    buffer.resize(len, 0.0);
    buffer
}

/// A [`scratch`] buffer of `len` zeros, for a caller that adds to it.
pub(super) fn zeroed(len: usize) -> Vec<f64> {
    let mut buffer = scratch(len);
    buffer.fill(0.0);
    buffer
}

/// Keeps `buffer` for a later [`scratch`] on this thread.
pub(super) fn keep(buffer: Vec<f64>) {
    RUN_BUFFERS.with_borrow_mut(|buffers| {
        if buffers.len() < MAX_KEPT_BUFFERS {
            buffers.push(buffer);
        }
    });
}

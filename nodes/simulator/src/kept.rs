//! Small per-thread caches of values a run derives from its settings alone
//! (a ride window, a track's amplitudes): the runs of a study share those
//! settings, so a worker's thread makes each once.

use std::cell::RefCell;
use std::rc::Rc;
use std::thread::LocalKey;

/// The last few values a thread made, by key, oldest first.
pub(crate) type Kept<K, V> = RefCell<Vec<(K, Rc<V>)>>;

/// The value of `key` in `cache`, made by `make` when the thread has none;
/// the cache keeps at most `limit`, dropping the oldest.
pub(crate) fn kept<K: PartialEq + 'static, V: ?Sized + 'static>(
    cache: &'static LocalKey<Kept<K, V>>,
    key: K,
    limit: usize,
    make: impl FnOnce() -> Rc<V>,
) -> Rc<V> {
    let found = cache.with_borrow(|values| {
        values
            .iter()
            .find(|(k, _)| *k == key)
            .map(|(_, value)| Rc::clone(value))
    });
    if let Some(value) = found {
        return value;
    }
    let made = make();
    cache.with_borrow_mut(|values| {
        if values.len() >= limit {
            values.remove(0);
        }
        values.push((key, Rc::clone(&made)));
    });
    made
}

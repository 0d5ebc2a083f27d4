//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

/// A path inside `../shared` (or `$IDRPPO_SHARED`). When it is missing the test is
/// skipped with a clear message, unless `IDRPPO_REQUIRE_SHARED=1` (set by `.ci/run`),
/// in which case its absence is a failure.
pub fn shared_or_skip(relative: &str) -> Option<PathBuf> {
    match idrppo::shared::shared_path(relative) {
        Some(p) => Some(p),
        None => {
            if std::env::var("IDRPPO_REQUIRE_SHARED").as_deref() == Ok("1") {
                panic!("shared data {relative} is required (IDRPPO_REQUIRE_SHARED=1) but missing");
            }
            eprintln!("SKIPPED: shared data {relative} not found (set IDRPPO_SHARED to the shared folder)");
            None
        }
    }
}

/// Two motions are identical: channel names, shape and every value to the bit.
pub fn assert_exact(a: &idrppo::motion::Motion, b: &idrppo::motion::Motion) {
    assert_eq!(a.channel_names(), b.channel_names());
    assert_eq!(a.data().shape(), b.data().shape());
    for (x, y) in a.data().iter().zip(b.data().iter()) {
        assert_eq!(x.to_bits(), y.to_bits(), "{x} vs {y}");
    }
}

/// `Idrppo::improved()` with a short schedule (10 x 10, refit 5 x 10): the fill tests' model.
pub fn quick_improved() -> idrppo::Idrppo {
    idrppo::Idrppo::improved()
        .latent_learning(idrppo::Iterations::new(10, 10))
        .refit(idrppo::Iterations::new(5, 10))
        .build()
        .unwrap()
}

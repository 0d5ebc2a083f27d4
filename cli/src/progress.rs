//! Progress bars on stderr (indicatif), fed by the library's observer.

//! Monte Carlo validation helpers (filled in by the estimators work).
#![deny(missing_docs)]

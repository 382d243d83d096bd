//! rover-runtime

//! motor-driver

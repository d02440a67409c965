//! Not available yet.

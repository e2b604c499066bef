//! The seed's three-pass frame (work in progress).

//! The CPU half-angle renderer of one region: the light-only pass and the shadowed colour pass, plus the scalar double-precision reference.

//! The four transfer curves (R, G, B, A): seed .curve files, exact evaluation, automatic curves from a histogram.

//! Where the tests find their data (work in progress).

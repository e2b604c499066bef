//! The half-angle slicing plan: half vector, eye order, global slice planes, the light buffer's frame.

//! Wang–Mendel rule learning.
